// A shared library without the plugin symbols: the loader's "missing entry point" error
// (tests/libidm/registry_test.cpp).
extern "C" int idm_test_not_a_plugin() { return 0; }
