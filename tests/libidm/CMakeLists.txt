idm_add_test(NAME libidm SRCS torch_runtime_test.cpp DEPS idm::libidm)
