# Torch-free evaluation parts: the files every evaluation writes (eval/eval_output.h) and the
# reference predictors (eval/reference.h, `idm eval --reference`). libidm's Evaluate uses them.
idm_add_library(NAME eval_reference
  SRCS eval/eval_output.cpp
       eval/reference.cpp
  PUBLIC_DEPS idm::training idm::diagnostics
  PRIVATE_DEPS spdlog::spdlog nlohmann_json::nlohmann_json Threads::Threads)

# Torch-free model descriptions: model configs (models/model_config.h) and the one list of models
# and encoders (models/model_registry.h), for programs without libtorch (reproduce_results, the
# fuzzers) as well as for libidm, which adds the factories (models/module_registry.h).
idm_add_library(NAME model_registry
  SRCS models/model_config.cpp
       models/model_registry.cpp
  PUBLIC_DEPS idm::common idm::geometry nlohmann_json::nlohmann_json)

# libidm: models, training and inference (libtorch). The only library that includes torch headers.
idm_add_library(NAME libidm
  SRCS torch_runtime.cpp
       models/encoders.cpp
       models/stableidm.cpp
       models/baselines.cpp
       models/factory.cpp
       models/plugins.cpp
       run.cpp
       train/checkpoint.cpp
       train/train_options.cpp
       train/trainer.cpp
       train/action_loss.cpp
       train/fk_loss.cpp
       pretrain/pretrain_net.cpp
       pretrain/pretrain.cpp
       pretrain/geometric_targets.cpp
       train/feature_cache.cpp
       infer/predictor.cpp
       eval/evaluate.cpp
       eval/nearest_reference.cpp
       annotate/annotate.cpp
       annotate/annotate_lerobot.cpp
       demo/demo.cpp
  PUBLIC_DEPS idm::training idm::eval_reference idm::model_registry idm::synth
  PRIVATE_DEPS ${TORCH_LIBRARIES} spdlog::spdlog nlohmann_json::nlohmann_json ${OpenCV_LIBS}
    ${CMAKE_DL_LIBS}
  PCH <torch/torch.h> <torch/script.h>)
target_compile_options(idm_libidm PRIVATE ${TORCH_CXX_FLAGS})
