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
# The feature cache's integrity checks (issue 32): checksums, NaNs, manifest against the episodes,
# corrupt encoder files.
# Augmented views in the feature cache (issue 27): one view as before, views deterministic and
# other than view 0, one view per window, training and resume with two views.
idm_add_test(NAME cache_views
  SRCS cache_views_test.cpp
  DEPS idm::libidm ${TORCH_LIBRARIES} nlohmann_json::nlohmann_json ${OpenCV_LIBS})
target_compile_options(test_cache_views PRIVATE ${TORCH_CXX_FLAGS})
target_precompile_headers(test_cache_views REUSE_FROM test_libidm)
idm_add_test(NAME feature_cache_integrity LABELS reliability
  SRCS feature_cache_integrity_test.cpp
  DEPS idm::libidm ${TORCH_LIBRARIES} nlohmann_json::nlohmann_json ${OpenCV_LIBS})
target_compile_options(test_feature_cache_integrity PRIVATE ${TORCH_CXX_FLAGS})
# idm annotate --format lerobot: the LeRobot v3.0 writer, shards + finalize, hyparquet, and a run
# trained on the written dataset.
idm_add_test(NAME annotate_lerobot
  SRCS annotate_lerobot_test.cpp
  DEPS idm::libidm idm::parquet ${TORCH_LIBRARIES} nlohmann_json::nlohmann_json ${OpenCV_LIBS})
target_compile_options(test_annotate_lerobot PRIVATE ${TORCH_CXX_FLAGS})
target_precompile_headers(test_annotate_lerobot REUSE_FROM test_libidm)
# idm eval --holdout (a run's validation episodes, model and constant) and the DFA options that
# keep its direction weights in use (issue 27).
idm_add_test(NAME holdout SRCS holdout_test.cpp
  DEPS idm::libidm ${TORCH_LIBRARIES} nlohmann_json::nlohmann_json ${OpenCV_LIBS})
target_compile_options(test_holdout PRIVATE ${TORCH_CXX_FLAGS})
target_precompile_headers(test_holdout REUSE_FROM test_libidm)
# The constant reference predictor (torch-free: links no libtorch).
idm_add_test(NAME reference SRCS reference_test.cpp
  DEPS idm::eval_reference nlohmann_json::nlohmann_json ${OpenCV_LIBS})

# idm pretrain: classes, TorchScript export, a tiny end-to-end run with resume.
idm_add_test(NAME pretrain
  SRCS pretrain_test.cpp
  DEPS idm::libidm ${TORCH_LIBRARIES} nlohmann_json::nlohmann_json ${OpenCV_LIBS})
target_compile_options(test_pretrain PRIVATE ${TORCH_CXX_FLAGS})
target_precompile_headers(test_pretrain REUSE_FROM test_libidm)

# idm pretrain, issue 27: class-balanced weights, Dice, depth and keypoint heads on tiny synth data.
idm_add_test(NAME pretrain_geometry
  SRCS pretrain_geometry_test.cpp
  DEPS idm::libidm ${TORCH_LIBRARIES} nlohmann_json::nlohmann_json ${OpenCV_LIBS})
target_compile_options(test_pretrain_geometry PRIVATE ${TORCH_CXX_FLAGS})
target_precompile_headers(test_pretrain_geometry REUSE_FROM test_libidm)

# The learning test: synth -> pretrain -> cached-feature heads -> eval beats the constant predictor
# (fixed steps and seed; about a minute of CPU). Label "learning".
idm_add_test(NAME learning TIMEOUT 900
  SRCS learning_test.cpp
  DEPS idm::libidm ${TORCH_LIBRARIES} nlohmann_json::nlohmann_json ${OpenCV_LIBS})
target_compile_options(test_learning PRIVATE ${TORCH_CXX_FLAGS})
target_precompile_headers(test_learning REUSE_FROM test_libidm)

# Plugins (libidm/models/plugins.h, docs/EXTENDING.md). The test plugin is a MODULE library that
# includes idm headers and links libtorch only, no idm library: its idm symbols resolve against the
# host (ENABLE_EXPORTS), so host and plugin share one registry. The second library has no entry
# point (the loader's error).
add_library(idm_test_plugin MODULE plugin/test_plugin.cpp)
target_include_directories(idm_test_plugin PRIVATE ${PROJECT_SOURCE_DIR})
target_link_libraries(idm_test_plugin PRIVATE ${TORCH_LIBRARIES} nlohmann_json::nlohmann_json)
target_compile_options(idm_test_plugin PRIVATE ${TORCH_CXX_FLAGS})
add_library(idm_test_no_entry_plugin MODULE plugin/no_entry.cpp)
# The model / encoder registry, a model registered in C++, and the test plugin loaded in-process.
idm_add_test(NAME registry
  SRCS registry_test.cpp
  DEPS idm::libidm ${TORCH_LIBRARIES} nlohmann_json::nlohmann_json ${OpenCV_LIBS})
target_compile_options(test_registry PRIVATE ${TORCH_CXX_FLAGS})
set_target_properties(test_registry PROPERTIES ENABLE_EXPORTS ON)
target_compile_definitions(test_registry PRIVATE
  IDM_TEST_PLUGIN="$<TARGET_FILE:idm_test_plugin>"
  IDM_TEST_NO_ENTRY_PLUGIN="$<TARGET_FILE:idm_test_no_entry_plugin>")
add_dependencies(test_registry idm_test_plugin idm_test_no_entry_plugin)
# Hostile plugins (issue 32): a plugin that registers a built-in's or another plugin's name, or
# throws a non-std value from its entry point (tests/libidm/plugin/hostile_plugin.cpp; the case is
# chosen by IDM_TEST_HOSTILE). In-process: the registries refuse a second registration of a name.
add_library(idm_test_hostile_plugin MODULE plugin/hostile_plugin.cpp)
target_include_directories(idm_test_hostile_plugin PRIVATE ${PROJECT_SOURCE_DIR})
target_link_libraries(idm_test_hostile_plugin PRIVATE ${TORCH_LIBRARIES} nlohmann_json::nlohmann_json)
target_compile_options(idm_test_hostile_plugin PRIVATE ${TORCH_CXX_FLAGS})
idm_add_test(NAME plugin_clash LABELS reliability
  SRCS plugin_clash_test.cpp
  DEPS idm::libidm ${TORCH_LIBRARIES} nlohmann_json::nlohmann_json ${OpenCV_LIBS})
target_compile_options(test_plugin_clash PRIVATE ${TORCH_CXX_FLAGS})
set_target_properties(test_plugin_clash PROPERTIES ENABLE_EXPORTS ON)
target_compile_definitions(test_plugin_clash PRIVATE
  IDM_TEST_PLUGIN="$<TARGET_FILE:idm_test_plugin>"
  IDM_TEST_HOSTILE_PLUGIN="$<TARGET_FILE:idm_test_hostile_plugin>")
add_dependencies(test_plugin_clash idm_test_plugin idm_test_hostile_plugin)

# The training loss options (issue 27): torch forward kinematics against geometry's FK and finite
# differences, the tolerance scale and weights of the action loss, a tiny run with the FK loss.
idm_add_test(NAME fk_loss
  SRCS fk_loss_test.cpp
  DEPS idm::libidm ${TORCH_LIBRARIES} nlohmann_json::nlohmann_json ${OpenCV_LIBS})
target_compile_options(test_fk_loss PRIVATE ${TORCH_CXX_FLAGS})
target_precompile_headers(test_fk_loss REUSE_FROM test_libidm)
