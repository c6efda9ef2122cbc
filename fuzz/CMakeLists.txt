# libFuzzer targets (IDM_FUZZ=ON, clang; scripts/fuzz.sh builds and runs them). The libraries
# they use are instrumented by idm_setup_fuzzing() (cmake/IdmHelpers.cmake); each target links
# libFuzzer's main. fuzz_config compiles libidm's model_config.cpp and train/train_options.cpp
# itself: they have no torch include, so the fuzz build needs no libtorch.
find_package(HDF5 REQUIRED COMPONENTS C)
find_library(IDM_TINYXML_LIB tinyxml REQUIRED)
find_library(IDM_CONSOLE_BRIDGE_LIB console_bridge REQUIRED)

# The readers under test, instrumented, without the rest of their libraries (renderer, synthetic
# benchmark, geometric truncation: PCL/CGAL/GL code that no reader needs and that would make
# this build several times longer). Same sources as idm_common + idm_geometry / idm_formats.
set(C ${PROJECT_SOURCE_DIR}/common)
set(G ${PROJECT_SOURCE_DIR}/geometry)
add_library(idm_fuzz_geometry STATIC ${C}/error.cpp ${C}/io.cpp ${C}/io_error.cpp ${G}/mesh.cpp
  ${G}/mesh_simplify.cpp ${G}/robot_model.cpp ${G}/urdf_loader.cpp ${G}/kinematics.cpp ${G}/camera.cpp
  ${G}/action_layout.cpp)
target_include_directories(idm_fuzz_geometry PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(idm_fuzz_geometry PUBLIC Eigen3::Eigen nlohmann_json::nlohmann_json
  spdlog::spdlog PRIVATE assimp::assimp urdfdom::urdfdom_model ${IDM_TINYXML_LIB}
  ${IDM_CONSOLE_BRIDGE_LIB} CGAL::CGAL)
_idm_target_defaults(idm_fuzz_geometry)

set(D ${PROJECT_SOURCE_DIR}/datasets/formats)
add_library(idm_fuzz_datasets STATIC ${D}/episode.cpp ${D}/episode_index.cpp ${D}/agibot_reader.cpp
  ${D}/agibot_camera.cpp ${D}/agibot_writer.cpp ${D}/hdf5_util.cpp ${D}/mask_values.cpp ${D}/npy.cpp ${D}/predictions.cpp
  ${D}/episode_source.cpp ${D}/agibot_source.cpp ${D}/sequential_video.cpp ${D}/lerobot.cpp
  ${D}/lerobot_source.cpp)
target_include_directories(idm_fuzz_datasets PUBLIC ${OpenCV_INCLUDE_DIRS}
  PRIVATE ${HDF5_C_INCLUDE_DIRS})
target_compile_definitions(idm_fuzz_datasets PRIVATE ${HDF5_C_DEFINITIONS})
target_link_libraries(idm_fuzz_datasets PUBLIC idm_fuzz_geometry idm_fuzz_parquet ${OpenCV_LIBS}
  PRIVATE ${HDF5_C_LIBRARIES} spdlog::spdlog Threads::Threads)
_idm_target_defaults(idm_fuzz_datasets)

# datasets/parquet: its own sources (deps.cmake); common/'s error and io come from
# idm_fuzz_common for fuzz_parquet alone (no geometry to build) and from idm_fuzz_geometry where
# the readers are linked together.
include(${PROJECT_SOURCE_DIR}/datasets/parquet/deps.cmake)
add_library(idm_fuzz_parquet STATIC ${IDM_PARQUET_SOURCES})
target_include_directories(idm_fuzz_parquet PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(idm_fuzz_parquet PUBLIC nlohmann_json::nlohmann_json PRIVATE ${IDM_PARQUET_DEPS})
_idm_target_defaults(idm_fuzz_parquet)
add_library(idm_fuzz_common STATIC ${C}/error.cpp ${C}/io.cpp ${C}/io_error.cpp)
target_include_directories(idm_fuzz_common PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(idm_fuzz_common PUBLIC nlohmann_json::nlohmann_json)
_idm_target_defaults(idm_fuzz_common)

add_library(idm_fuzz_h5_mutator STATIC h5_mutator.cpp)
target_include_directories(idm_fuzz_h5_mutator PUBLIC ${PROJECT_SOURCE_DIR}
  PRIVATE ${HDF5_C_INCLUDE_DIRS})
target_compile_definitions(idm_fuzz_h5_mutator PRIVATE ${HDF5_C_DEFINITIONS})
target_link_libraries(idm_fuzz_h5_mutator PUBLIC ${HDF5_C_LIBRARIES})

# idm_add_fuzzer(NAME fuzz_x SRCS x.cpp DEPS ...)
function(idm_add_fuzzer)
  cmake_parse_arguments(ARG "" "NAME" "SRCS;DEPS" ${ARGN})
  add_executable(${ARG_NAME} ${ARG_SRCS})
  target_link_libraries(${ARG_NAME} PRIVATE ${ARG_DEPS})
  target_include_directories(${ARG_NAME} PRIVATE ${PROJECT_SOURCE_DIR})
  target_link_options(${ARG_NAME} PRIVATE -fsanitize=fuzzer)
  _idm_target_defaults(${ARG_NAME})
  set_target_properties(${ARG_NAME} PROPERTIES RUNTIME_OUTPUT_DIRECTORY "${PROJECT_BINARY_DIR}/bin")
endfunction()

idm_add_fuzzer(NAME fuzz_urdf SRCS fuzz_urdf.cpp DEPS idm_fuzz_geometry)
idm_add_fuzzer(NAME fuzz_npy SRCS fuzz_npy.cpp DEPS idm_fuzz_datasets)
idm_add_fuzzer(NAME fuzz_proprio_h5 SRCS fuzz_proprio_h5.cpp DEPS idm_fuzz_datasets idm_fuzz_h5_mutator)
idm_add_fuzzer(NAME fuzz_masks SRCS fuzz_masks.cpp DEPS idm_fuzz_datasets idm_fuzz_h5_mutator
  ${OpenCV_LIBS})
idm_add_fuzzer(NAME fuzz_predictions SRCS fuzz_predictions.cpp
  DEPS idm_fuzz_datasets idm_fuzz_h5_mutator)
idm_add_fuzzer(NAME fuzz_parquet SRCS fuzz_parquet.cpp DEPS idm_fuzz_parquet idm_fuzz_common)
idm_add_fuzzer(NAME fuzz_config SRCS fuzz_config.cpp ${PROJECT_SOURCE_DIR}/libidm/models/model_config.cpp
  ${PROJECT_SOURCE_DIR}/libidm/models/model_registry.cpp
  ${PROJECT_SOURCE_DIR}/libidm/train/train_options.cpp DEPS idm_fuzz_geometry)

# Seeds the fuzzers start from, written by the toolkit's own writers (scripts/fuzz.sh adds
# `idm synth` output and robot URDFs when they are there).
add_executable(fuzz_make_seeds make_seeds.cpp ${PROJECT_SOURCE_DIR}/libidm/models/model_config.cpp
  ${PROJECT_SOURCE_DIR}/libidm/models/model_registry.cpp
  ${PROJECT_SOURCE_DIR}/libidm/train/train_options.cpp)
target_link_libraries(fuzz_make_seeds PRIVATE idm_fuzz_datasets idm_fuzz_parquet idm_fuzz_geometry
  ${OpenCV_LIBS})
target_link_options(fuzz_make_seeds PRIVATE -fsanitize=address,undefined)
_idm_target_defaults(fuzz_make_seeds)
set_target_properties(fuzz_make_seeds PROPERTIES RUNTIME_OUTPUT_DIRECTORY "${PROJECT_BINARY_DIR}/bin")

# The file readers' unit tests, compiled against the same instrumented reader libraries and run
# under ASan + UBSan by `scripts/fuzz.sh --reader-tests` (CI, docs/RELIABILITY.md "Sanitizers"):
# the tests of tests/datasets and tests/geometry that need nothing beyond the readers.
find_package(GTest)
if(GTest_FOUND)
  set(T ${PROJECT_SOURCE_DIR}/tests)
  add_executable(test_readers_sanitized
    ${T}/datasets/episode_index_test.cpp ${T}/datasets/episode_roundtrip_test.cpp
    ${T}/datasets/episode_errors_test.cpp ${T}/datasets/agibot_samples_test.cpp
    ${T}/datasets/npy_test.cpp ${T}/datasets/fuzz_regression_test.cpp
    ${T}/geometry/urdf_loader_test.cpp ${T}/geometry/camera_test.cpp ${T}/common/error_test.cpp
    ${T}/geometry/mesh_test.cpp ${T}/parquet/parquet_roundtrip_test.cpp
    ${T}/parquet/parquet_errors_test.cpp ${T}/parquet/parquet_samples_test.cpp
    ${T}/parquet/parquet_bounds_test.cpp ${T}/datasets/lerobot_info_bounds_test.cpp)
  target_include_directories(test_readers_sanitized PRIVATE ${PROJECT_SOURCE_DIR}
    ${HDF5_C_INCLUDE_DIRS})
  target_compile_definitions(test_readers_sanitized PRIVATE ${HDF5_C_DEFINITIONS}
    IDM_SOURCE_DIR="${PROJECT_SOURCE_DIR}" IDM_SHARED_DIR="${PROJECT_SOURCE_DIR}/../shared"
    IDM_BINARY_DIR="${PROJECT_BINARY_DIR}")
  target_link_libraries(test_readers_sanitized PRIVATE idm_fuzz_datasets idm_fuzz_parquet
    idm_fuzz_geometry ${HDF5_C_LIBRARIES}
    ${OpenCV_LIBS} GTest::gtest GTest::gtest_main)
  _idm_target_defaults(test_readers_sanitized)
  set_target_properties(test_readers_sanitized PROPERTIES
    RUNTIME_OUTPUT_DIRECTORY "${PROJECT_BINARY_DIR}/bin")
  include(GoogleTest)
  gtest_discover_tests(test_readers_sanitized
    PROPERTIES LABELS sanitized_readers TIMEOUT 900 DISCOVERY_TIMEOUT 120)
endif()
