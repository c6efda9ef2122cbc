idm_add_test(NAME viz SRCS renderer_test.cpp real_robot_render_test.cpp DEPS idm::viz)
