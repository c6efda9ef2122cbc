idm_add_test(NAME datasets SRCS episode_index_test.cpp DEPS idm::datasets)
