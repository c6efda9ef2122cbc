idm_add_test(NAME datasets
  SRCS
    episode_index_test.cpp
    episode_roundtrip_test.cpp
    episode_errors_test.cpp
    agibot_samples_test.cpp
    npy_test.cpp
  DEPS idm::datasets ${OpenCV_LIBS})
include(${CMAKE_CURRENT_SOURCE_DIR}/synth_tests.cmake OPTIONAL)
idm_add_test(NAME windows SRCS window_dataset_test.cpp DEPS idm::datasets ${OpenCV_LIBS})
