idm_add_test(NAME cli SRCS cli_test.cpp cli_train_test.cpp cli_occupancy_test.cpp cli_orient_test.cpp cli_render_test.cpp cli_figures_test.cpp cli_dataset_test.cpp DEPS idm::cli ${OpenCV_LIBS})
target_compile_definitions(test_cli PRIVATE IDM_EXE="$<TARGET_FILE:idm>")
add_dependencies(test_cli idm)

# Reliability through the executable (docs/RELIABILITY.md): bad input, SIGKILL + resume, hostile
# paths, the annotate soak. Its own target (ctest -L reliability): the kill tests run whole jobs.
idm_add_test(NAME cli_reliability SRCS cli_reliability_test.cpp cli_kill_test.cpp
  DEPS idm::cli ${OpenCV_LIBS} LABELS reliability TIMEOUT 600)
target_compile_definitions(test_cli_reliability PRIVATE IDM_EXE="$<TARGET_FILE:idm>")
add_dependencies(test_cli_reliability idm)

# LeRobot end to end through the executable: synth -> annotate --format lerobot (shards +
# --finalize) -> train --format lerobot -> eval as train.json records.
idm_add_test(NAME cli_lerobot SRCS cli_lerobot_test.cpp DEPS nlohmann_json::nlohmann_json)
target_include_directories(test_cli_lerobot PRIVATE ${PROJECT_SOURCE_DIR})
target_compile_definitions(test_cli_lerobot PRIVATE IDM_EXE="$<TARGET_FILE:idm>")
add_dependencies(test_cli_lerobot idm)

# --plugin through the executable: train with the test plugin (tests/libidm/plugin/), eval with
# and without it, idm models.
idm_add_test(NAME cli_plugin SRCS cli_plugin_test.cpp DEPS nlohmann_json::nlohmann_json)
target_include_directories(test_cli_plugin PRIVATE ${PROJECT_SOURCE_DIR})
target_compile_definitions(test_cli_plugin PRIVATE IDM_EXE="$<TARGET_FILE:idm>"
  IDM_TEST_PLUGIN="$<TARGET_FILE:idm_test_plugin>")
add_dependencies(test_cli_plugin idm idm_test_plugin)

# Hostile plugins through the executable (issue 32): name clashes with a built-in and with another
# plugin, an entry point throwing a non-std value: exit 1 naming both files, never an abort; and
# `train --encoder` with a corrupt TorchScript file: one line naming it, no libtorch stack trace.
idm_add_test(NAME cli_plugin_hostile SRCS cli_plugin_hostile_test.cpp cli_encoder_file_test.cpp
  LABELS reliability
  DEPS nlohmann_json::nlohmann_json)
target_include_directories(test_cli_plugin_hostile PRIVATE ${PROJECT_SOURCE_DIR})
target_compile_definitions(test_cli_plugin_hostile PRIVATE IDM_EXE="$<TARGET_FILE:idm>"
  IDM_TEST_PLUGIN="$<TARGET_FILE:idm_test_plugin>"
  IDM_TEST_HOSTILE_PLUGIN="$<TARGET_FILE:idm_test_hostile_plugin>")
add_dependencies(test_cli_plugin_hostile idm idm_test_plugin idm_test_hostile_plugin)

# idm robot render --background (the real-frame check) through the executable.
idm_add_test(NAME cli_real_frame SRCS cli_real_frame_test.cpp DEPS ${OpenCV_LIBS})
target_compile_definitions(test_cli_real_frame PRIVATE IDM_EXE="$<TARGET_FILE:idm>")
add_dependencies(test_cli_real_frame idm)

# idm perturb through the executable: exit codes of bad input, a checked dataset out, resume.
idm_add_test(NAME cli_perturb SRCS cli_perturb_test.cpp DEPS idm::formats ${OpenCV_LIBS})
target_compile_definitions(test_cli_perturb PRIVATE IDM_EXE="$<TARGET_FILE:idm>")
add_dependencies(test_cli_perturb idm)

# Hostile paths from LeRobot data files and --finalize's staged inputs through the executable
# (issue 32): nothing written outside --out, the old dataset unchanged by a refused finalize.
idm_add_test(NAME cli_reliability_paths SRCS cli_hostile_paths_test.cpp
  DEPS idm::formats idm::parquet ${OpenCV_LIBS} LABELS reliability TIMEOUT 600)
target_compile_definitions(test_cli_reliability_paths PRIVATE IDM_EXE="$<TARGET_FILE:idm>")
add_dependencies(test_cli_reliability_paths idm)

# Issue 32's silent acceptance and unclear messages through the executable (helper "silent"):
# perturb's severity and --out, replay scenes and results, masks that see no robot, LeRobot
# masks of another size and actions of another width, a run on another robot's data. Named
# cli_reliability_* so that `ctest -L reliability` (a regex over the target-name label) runs it.
idm_add_test(NAME cli_reliability_silent SRCS cli_hostile_silent_test.cpp
  DEPS idm::formats nlohmann_json::nlohmann_json ${OpenCV_LIBS} LABELS reliability TIMEOUT 600)
target_include_directories(test_cli_reliability_silent PRIVATE ${PROJECT_SOURCE_DIR})
target_compile_definitions(test_cli_reliability_silent PRIVATE IDM_EXE="$<TARGET_FILE:idm>")
add_dependencies(test_cli_reliability_silent idm)

# Disk full through the executable (docs/RELIABILITY.md): eval, annotate, train and synth under
# `ulimit -f` with SIGXFSZ ignored exit 1 naming the file, leave no temporary, and rerun cleanly.
# The name holds "reliability" so that `ctest -L reliability` (a regex over the one label, the
# name) selects it.
idm_add_test(NAME cli_reliability_diskfull SRCS cli_diskfull_test.cpp
  DEPS idm::cli CLI11::CLI11 nlohmann_json::nlohmann_json LABELS reliability TIMEOUT 600)
target_include_directories(test_cli_reliability_diskfull PRIVATE ${PROJECT_SOURCE_DIR})
target_compile_definitions(test_cli_reliability_diskfull PRIVATE IDM_EXE="$<TARGET_FILE:idm>")
add_dependencies(test_cli_reliability_diskfull idm)
