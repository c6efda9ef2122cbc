# geometry: robot model (URDF, meshes), kinematics, camera, built-in robot. No torch, no OpenGL.
idm_add_library(NAME geometry
  SRCS
    error.cpp
    mesh.cpp
    mesh_simplify.cpp
    robot_model.cpp
    urdf_loader.cpp
    kinematics.cpp
    camera.cpp
    action_layout.cpp
    builtin_robot.cpp
    io.cpp
  PUBLIC_DEPS Eigen3::Eigen nlohmann_json::nlohmann_json
  PRIVATE_DEPS assimp::assimp urdfdom::urdfdom_model CGAL::CGAL spdlog::spdlog)
target_compile_definitions(idm_geometry PRIVATE
  IDM_BUILTIN_ROBOT_SOURCE_DIR="${CMAKE_CURRENT_SOURCE_DIR}/robots/stableidm_dual_arm")
