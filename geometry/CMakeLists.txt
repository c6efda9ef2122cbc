# geometry: robot model (URDF, meshes), kinematics, camera, built-in robot. No torch, no OpenGL.
# urdfdom's own XML parser (TinyXML 1) and logger (console_bridge): used directly for document
# order, line numbers in XML errors and capturing urdfdom's messages.
find_library(IDM_TINYXML_LIB tinyxml REQUIRED)
find_library(IDM_CONSOLE_BRIDGE_LIB console_bridge REQUIRED)

idm_add_library(NAME geometry
  SRCS
    mesh.cpp
    mesh_simplify.cpp
    robot_model.cpp
    urdf_loader.cpp
    kinematics.cpp
    camera.cpp
    action_layout.cpp
    builtin_robot.cpp
    smoothness.cpp
    orientation_stats.cpp
    mesh_compare.cpp
    robot_summary.cpp
    ee_pose_ik.cpp
  PUBLIC_DEPS idm::common Eigen3::Eigen nlohmann_json::nlohmann_json
  PRIVATE_DEPS assimp::assimp urdfdom::urdfdom_model ${IDM_TINYXML_LIB} ${IDM_CONSOLE_BRIDGE_LIB}
    CGAL::CGAL spdlog::spdlog ${OCTOMAP_LIBRARIES})
target_include_directories(idm_geometry PRIVATE ${OCTOMAP_INCLUDE_DIRS})
target_compile_definitions(idm_geometry PRIVATE
  IDM_BUILTIN_ROBOT_SOURCE_DIR="${CMAKE_CURRENT_SOURCE_DIR}/robots/stableidm_dual_arm")
