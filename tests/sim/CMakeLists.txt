# idm replay in-process (sim/replay.h): GT replay per template, perturbed trajectories fail,
# bad input (a URDF MuJoCo cannot compile, a plan without a goal, predictions of another dataset),
# determinism, resume, and what idm report --replay reads of a summary. Generates a 20-episode synth dataset at 32x32.
idm_add_test(NAME sim SRCS replay_test.cpp DEPS idm::sim idm::synth idm::diagnostics TIMEOUT 900 TORCH_FREE)
