# The CLI: `idm <command>`. Commands live in the idm_cli library (tested in tests/apps); main.cpp
# only dispatches.
idm_add_library(NAME cli
  SRCS cli.cpp progress.cpp robot_flags.cpp dataset_flags.cpp cmd_robot.cpp cmd_demo.cpp cmd_dataset.cpp cmd_dataset_show.cpp cmd_synth.cpp
    cmd_perturb.cpp
    cmd_render.cpp
    cmd_occupancy.cpp cmd_smooth.cpp
    cmd_masks.cpp cmd_sensitivity.cpp
    cmd_orient.cpp cmd_geomerr.cpp
    cmd_train.cpp cmd_pretrain.cpp cmd_eval.cpp cmd_annotate.cpp
    cmd_figures.cpp cmd_curves.cpp
    cmd_report.cpp
    cmd_models.cpp plugin_flags.cpp
    cmd_replay.cpp
  PUBLIC_DEPS idm::libidm idm::synth idm::perturb idm::diagnostics idm::sim idm::viz
  PRIVATE_DEPS CLI11::CLI11 spdlog::spdlog ${OpenCV_LIBS})
add_executable(idm main.cpp)
target_link_libraries(idm PRIVATE idm::cli)
# Plugins (--plugin, libidm/models/plugins.h) resolve their idm symbols against the executable:
# -rdynamic puts them in its dynamic symbol table, so a plugin never holds a second registry.
set_target_properties(idm PROPERTIES ENABLE_EXPORTS ON)
# build/bin/idm, the path the README uses.
set_target_properties(idm PROPERTIES RUNTIME_OUTPUT_DIRECTORY "${PROJECT_BINARY_DIR}/bin")

