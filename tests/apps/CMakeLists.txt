idm_add_test(NAME cli SRCS cli_test.cpp cli_train_test.cpp cli_occupancy_test.cpp cli_orient_test.cpp cli_render_test.cpp cli_figures_test.cpp DEPS idm::cli ${OpenCV_LIBS})
target_compile_definitions(test_cli PRIVATE IDM_EXE="$<TARGET_FILE:idm>")
add_dependencies(test_cli idm)
