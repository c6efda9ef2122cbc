idm_add_test(NAME geometry
  SRCS
    mesh_test.cpp
    mesh_simplify_test.cpp
    urdf_loader_test.cpp
    kinematics_test.cpp
    camera_test.cpp
    action_layout_test.cpp
    builtin_robot_test.cpp
    real_robots_test.cpp
  DEPS idm::geometry TORCH_FREE)
idm_add_test(NAME smoothness SRCS smoothness_test.cpp DEPS idm::geometry TORCH_FREE)
idm_add_test(NAME mesh_compare SRCS mesh_compare_test.cpp DEPS idm::geometry TORCH_FREE)
