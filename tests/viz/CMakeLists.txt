idm_add_test(NAME viz SRCS renderer_test.cpp real_robot_render_test.cpp DEPS idm::viz)
idm_add_test(NAME overlay SRCS overlay_test.cpp mesh_export_test.cpp DEPS idm::viz assimp::assimp)
