# The tests that link no libtorch (idm_add_test ... TORCH_FREE) build with this target alone.
add_custom_target(torch_free_tests)
add_subdirectory(geometry)
add_subdirectory(viz)
add_subdirectory(datasets)
add_subdirectory(diagnostics)
add_subdirectory(libidm)
add_subdirectory(apps)
