# The tests that link no libtorch (idm_add_test ... TORCH_FREE) build with this target alone.
add_custom_target(torch_free_tests)
add_subdirectory(common)
add_subdirectory(geometry)
add_subdirectory(viz)
add_subdirectory(datasets)
add_subdirectory(parquet)
add_subdirectory(diagnostics)
add_subdirectory(libidm)
add_subdirectory(apps)
# The labels of the TORCH_FREE tests as one ctest -L regex (scripts/test.sh --torch-free).
get_property(idm_torch_free GLOBAL PROPERTY IDM_TORCH_FREE_TESTS)
list(JOIN idm_torch_free "|" idm_torch_free)
file(WRITE ${PROJECT_BINARY_DIR}/torch_free_tests.regex "^(${idm_torch_free})$\n")
