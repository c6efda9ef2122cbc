idm_add_test(NAME viz SRCS renderer_test.cpp DEPS idm::viz)
