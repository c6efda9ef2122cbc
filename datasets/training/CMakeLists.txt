# training: the window pipeline the trainer and the evaluators read episodes through
# (window_dataset.h: decoded, resized, cached frames and action windows). No torch.
idm_add_library(NAME training
  SRCS
    window_dataset.cpp
    view_augment.cpp
  PUBLIC_DEPS idm::formats
  PRIVATE_DEPS spdlog::spdlog ${OpenCV_LIBS} Threads::Threads)
