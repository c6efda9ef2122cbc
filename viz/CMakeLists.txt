# viz: offscreen renderer (EGL/OpenGL through libepoxy). No torch.
idm_add_library(NAME viz
  SRCS renderer.cpp
  PUBLIC_DEPS idm::geometry ${OpenCV_LIBS}
  PRIVATE_DEPS PkgConfig::EPOXY spdlog::spdlog)
target_include_directories(idm_viz PUBLIC ${OpenCV_INCLUDE_DIRS})
