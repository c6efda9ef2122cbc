idm_add_test(NAME datasets SRCS episode_index_test.cpp DEPS idm::datasets)
include(${CMAKE_CURRENT_SOURCE_DIR}/synth_tests.cmake OPTIONAL)
