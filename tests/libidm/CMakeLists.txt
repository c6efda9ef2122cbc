idm_add_test(NAME libidm
  SRCS torch_runtime_test.cpp
       model_config_test.cpp
       stableidm_test.cpp
       baselines_test.cpp
  DEPS idm::libidm ${TORCH_LIBRARIES} nlohmann_json::nlohmann_json)
target_compile_options(test_libidm PRIVATE ${TORCH_CXX_FLAGS})
target_precompile_headers(test_libidm PRIVATE <torch/torch.h> <torch/script.h> <gtest/gtest.h>)
# Training, checkpoints, evaluation, streaming and annotation on a tiny on-disk dataset.
idm_add_test(NAME train
  SRCS train_test.cpp annotate_test.cpp feature_cache_test.cpp
  DEPS idm::libidm ${TORCH_LIBRARIES} nlohmann_json::nlohmann_json ${OpenCV_LIBS})
target_compile_options(test_train PRIVATE ${TORCH_CXX_FLAGS})
target_precompile_headers(test_train REUSE_FROM test_libidm)
# The constant reference predictor (torch-free: links no libtorch).
idm_add_test(NAME reference SRCS reference_test.cpp
  DEPS idm::eval_reference nlohmann_json::nlohmann_json ${OpenCV_LIBS})

# idm pretrain: classes, TorchScript export, a tiny end-to-end run with resume.
idm_add_test(NAME pretrain
  SRCS pretrain_test.cpp
  DEPS idm::libidm ${TORCH_LIBRARIES} nlohmann_json::nlohmann_json ${OpenCV_LIBS})
target_compile_options(test_pretrain PRIVATE ${TORCH_CXX_FLAGS})
target_precompile_headers(test_pretrain REUSE_FROM test_libidm)

# The learning test: synth -> pretrain -> cached-feature heads -> eval beats the constant predictor
# (fixed steps and seed; about a minute of CPU). Label "learning".
idm_add_test(NAME learning TIMEOUT 900
  SRCS learning_test.cpp
  DEPS idm::libidm ${TORCH_LIBRARIES} nlohmann_json::nlohmann_json ${OpenCV_LIBS})
target_compile_options(test_learning PRIVATE ${TORCH_CXX_FLAGS})
target_precompile_headers(test_learning REUSE_FROM test_libidm)
