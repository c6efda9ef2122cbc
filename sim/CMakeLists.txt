# sim: open-loop replay of trajectories in physics (MuJoCo 2.2, Debian's libmujoco-dev): the
# synthetic benchmark's episodes as MuJoCo scenes, the templates' goals, `idm replay`
# (docs/REPLAY.md). No torch; MuJoCo is a PRIVATE dependency (public headers do not include it).
find_package(mujoco 2.2 REQUIRED)
idm_add_library(NAME sim
  SRCS replay_plan.cpp replay_mujoco.cpp replay_driver.cpp
  PUBLIC_DEPS idm::formats idm::geometry
  PRIVATE_DEPS mujoco::mujoco)
