# synth: the synthetic truncation benchmark (`idm synth`): scenes, task templates, minimum-jerk
# trajectories, SAM-like mask corruption; renders through viz and writes through formats.
idm_add_library(NAME synth
  SRCS
    trajectory.cpp
    mask_corruption.cpp
    mask_augment.cpp
    synth_scene.cpp
    synth_tasks.cpp
    synth.cpp
  PUBLIC_DEPS idm::formats idm::viz
  PRIVATE_DEPS spdlog::spdlog ${OpenCV_LIBS} Threads::Threads)
