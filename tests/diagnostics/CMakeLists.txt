# diagnostics/: the figure builders and MakeFigures in-process (no torch; MakeFigures needs
# gnuplot), and `idm figures` against the library (runs the executable).
idm_add_test(NAME diagnostics SRCS figures_test.cpp make_figures_test.cpp own_figure_test.cpp
  DEPS idm::diagnostics TORCH_FREE)
# Robustness curves and tables over idm perturb evals (diagnostics/robustness.h).
idm_add_test(NAME robustness SRCS robustness_test.cpp DEPS idm::diagnostics TORCH_FREE)
idm_add_test(NAME diagnostics_cli SRCS cli_parity_test.cpp DEPS idm::diagnostics)
target_compile_definitions(test_diagnostics_cli PRIVATE IDM_EXE="$<TARGET_FILE:idm>")
add_dependencies(test_diagnostics_cli idm)
idm_add_test(NAME orientation SRCS orientation_test.cpp DEPS idm::diagnostics ${OpenCV_LIBS} TORCH_FREE)
# RenderEpisode (idm render), MakeReport (idm report) and the overlay pipeline in-process, on a
# small synth dataset with a hand-made eval folder (synth_eval_fixture.h); EXTENDING.md recipe 5
# (own_diagnostic_test.cpp).
idm_add_test(NAME diagnostics_render SRCS render_episode_test.cpp make_report_test.cpp
  own_diagnostic_test.cpp DEPS idm::diagnostics idm::synth TORCH_FREE)
# The drivers of idm occupancy / smooth / geomerr / orient in-process, on a small synth dataset.
idm_add_test(NAME diagnostics_drivers SRCS drivers_test.cpp DEPS idm::diagnostics idm::synth
  TORCH_FREE)
# idm masks (RenderKinematicMasks) in-process: synth's masks reproduced from labels + calibration,
# the real G1 over the real proprio_stats.h5 (../shared; skips without), resume and bad input.
idm_add_test(NAME kinematic_masks SRCS kinematic_masks_test.cpp DEPS idm::diagnostics idm::synth
  TORCH_FREE)
# ReadReplaySummary (idm report --replay) on summary.json files with fields of another type.
idm_add_test(NAME replay_summary SRCS replay_summary_test.cpp DEPS idm::diagnostics TORCH_FREE)
# The statistics of the DFA weights alone (dfa_weight_stats.h) on hand-made predictions, and
# idm orient's chance agreement / kappa (link_orientation.h) on constructed frames.
idm_add_test(NAME dfa_weight_stats SRCS dfa_weight_stats_test.cpp orient_chance_test.cpp
  DEPS idm::diagnostics TORCH_FREE)
# idm report's "DFA weights" table on index.html (MakeReport in-process on the small synth eval).
idm_add_test(NAME report_dfa_weights SRCS report_dfa_weights_test.cpp
  DEPS idm::diagnostics idm::synth TORCH_FREE)
# idm sensitivity (AnalyzeSensitivity) in-process on a tiny synth dataset: changed mask pixels per
# joint step and size, zero step, pixel-size scaling, bad input, determinism.
idm_add_test(NAME joint_sensitivity SRCS joint_sensitivity_test.cpp DEPS idm::diagnostics
  idm::synth TORCH_FREE)
