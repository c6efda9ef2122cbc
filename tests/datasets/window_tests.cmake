idm_add_test(NAME windows SRCS ${CMAKE_CURRENT_SOURCE_DIR}/window_dataset_test.cpp DEPS idm::datasets ${OpenCV_LIBS})
