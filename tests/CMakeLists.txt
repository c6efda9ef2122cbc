# The tests that link no libtorch (idm_add_test ... TORCH_FREE) build with this target alone.
add_custom_target(torch_free_tests)
add_subdirectory(common)
add_subdirectory(geometry)
add_subdirectory(viz)
add_subdirectory(datasets)
add_subdirectory(parquet)
add_subdirectory(diagnostics)
add_subdirectory(sim)
add_subdirectory(libidm)
add_subdirectory(apps)
# The layering of docs/ARCHITECTURE.md (scripts/check_layers.sh): the tree is clean, and a tree with
# upward includes is refused.
add_test(NAME layers COMMAND bash ${PROJECT_SOURCE_DIR}/scripts/check_layers.sh ${PROJECT_SOURCE_DIR})
add_test(NAME layers_refuse_upward_includes
  COMMAND bash ${PROJECT_SOURCE_DIR}/scripts/check_layers.sh
          ${PROJECT_SOURCE_DIR}/tests/support/layers_violation)
set_tests_properties(layers layers_refuse_upward_includes PROPERTIES LABELS layers TIMEOUT 60)
set_tests_properties(layers_refuse_upward_includes PROPERTIES
  PASS_REGULAR_EXPRESSION "geometry may not include viz/renderer.h.*diagnostics may not include libidm/run.h|diagnostics may not include libidm/run.h.*geometry may not include viz/renderer.h")
set_property(GLOBAL APPEND PROPERTY IDM_TORCH_FREE_TESTS layers)

# The labels of the TORCH_FREE tests as one ctest -L regex (scripts/test.sh --torch-free).
get_property(idm_torch_free GLOBAL PROPERTY IDM_TORCH_FREE_TESTS)
list(JOIN idm_torch_free "|" idm_torch_free)
file(WRITE ${PROJECT_BINARY_DIR}/torch_free_tests.regex "^(${idm_torch_free})$\n")
