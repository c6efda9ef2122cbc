# viz: offscreen renderer (EGL/OpenGL through libepoxy). No torch.
idm_add_library(NAME viz
  SRCS renderer.cpp overlay.cpp mesh_export.cpp html_report.cpp report_viewer.cpp
    report_viewer_js.cpp plots.cpp training_curves.cpp
    image_file.cpp
  PUBLIC_DEPS idm::geometry ${OpenCV_LIBS}
  PRIVATE_DEPS PkgConfig::EPOXY spdlog::spdlog assimp::assimp)
target_include_directories(idm_viz PUBLIC ${OpenCV_INCLUDE_DIRS})
