# libidm: models, training and inference (libtorch). The only library that includes torch headers.
idm_add_library(NAME libidm
  SRCS torch_runtime.cpp
  PUBLIC_DEPS idm::datasets
  PRIVATE_DEPS ${TORCH_LIBRARIES} spdlog::spdlog)
target_compile_options(idm_libidm PRIVATE ${TORCH_CXX_FLAGS})
