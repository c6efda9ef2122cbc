# Helpers shared by every folder: one rule per target kind (COLMAP's COLMAP_ADD_LIBRARY, Ceres' CERES_TEST).

function(idm_setup_ccache)
  if(IDM_USE_CCACHE)
    find_program(IDM_CCACHE ccache)
    if(IDM_CCACHE)
      set(CMAKE_C_COMPILER_LAUNCHER "${IDM_CCACHE}" PARENT_SCOPE)
      set(CMAKE_CXX_COMPILER_LAUNCHER "${IDM_CCACHE}" PARENT_SCOPE)
      message(STATUS "ccache: ${IDM_CCACHE}")
    endif()
  endif()
endfunction()

# IDM_SANITIZE (ON or e.g. "address;undefined"): compile and link every target of this project with
# those sanitizers; UBSan findings abort (-fno-sanitize-recover) so CTest sees them as failures.
function(idm_setup_sanitizers)
  if(NOT IDM_SANITIZE)
    return()
  endif()
  set(list ${IDM_SANITIZE})
  if(IDM_SANITIZE STREQUAL "ON" OR IDM_SANITIZE STREQUAL "1" OR IDM_SANITIZE STREQUAL "TRUE")
    set(list address undefined)
  endif()
  list(JOIN list "," joined)
  set(flags -fsanitize=${joined} -fno-omit-frame-pointer)
  if("undefined" IN_LIST list)
    list(APPEND flags -fno-sanitize-recover=undefined)
  endif()
  message(STATUS "Sanitizers: ${joined}")
  add_compile_options(${flags})
  add_link_options(-fsanitize=${joined})
endfunction()

# IDM_FUZZ: clang only; every target gets libFuzzer's coverage instrumentation (fuzzer-no-link)
# with ASan and UBSan; the fuzz targets themselves link -fsanitize=fuzzer (fuzz/CMakeLists.txt).
function(idm_setup_fuzzing)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "IDM_FUZZ=ON needs clang: CC=clang CXX=clang++ cmake ... (scripts/fuzz.sh)")
  endif()
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-omit-frame-pointer
    -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endfunction()

function(_idm_target_defaults target)
  target_compile_options(${target} PRIVATE
    $<$<CXX_COMPILER_ID:GNU,Clang>:-Wall -Wextra -Wno-unused-parameter>)
  if(IDM_WARNINGS_AS_ERRORS)
    target_compile_options(${target} PRIVATE $<$<CXX_COMPILER_ID:GNU,Clang>:-Werror>)
  endif()
endfunction()

# idm_add_library(NAME name SRCS a.cpp ... [PUBLIC_DEPS ...] [PRIVATE_DEPS ...] [PCH header ...])
# Creates idm_<name> (alias idm::<name>); headers are included as "<folder>/<file>.h" from the root.
function(idm_add_library)
  cmake_parse_arguments(ARG "" "NAME" "SRCS;PUBLIC_DEPS;PRIVATE_DEPS;PCH" ${ARGN})
  set(target idm_${ARG_NAME})
  add_library(${target} STATIC ${ARG_SRCS})
  add_library(idm::${ARG_NAME} ALIAS ${target})
  target_include_directories(${target} PUBLIC ${PROJECT_SOURCE_DIR})
  target_link_libraries(${target} PUBLIC ${ARG_PUBLIC_DEPS} PRIVATE ${ARG_PRIVATE_DEPS})
  if(ARG_PCH)
    target_precompile_headers(${target} PRIVATE ${ARG_PCH})
  endif()
  _idm_target_defaults(${target})
endfunction()

# idm_add_test(NAME name SRCS a_test.cpp ... DEPS ... [LABELS ...] [TIMEOUT s] [TORCH_FREE])
# One GoogleTest executable per call, each TEST registered with CTest (gtest_discover_tests).
# TORCH_FREE: the test links no libtorch (geometry, viz, datasets, diagnostics only): built by
# the target torch_free_tests and listed in <build>/torch_free_tests.regex (a ctest -L regex of
# their labels), so that scripts/test.sh --sanitize --torch-free builds and runs only those.
function(idm_add_test)
  cmake_parse_arguments(ARG "TORCH_FREE" "NAME;TIMEOUT" "SRCS;DEPS;LABELS" ${ARGN})
  set(target test_${ARG_NAME})
  add_executable(${target} ${ARG_SRCS})
  if(ARG_TORCH_FREE)
    set_property(GLOBAL APPEND PROPERTY IDM_TORCH_FREE_TESTS ${ARG_NAME})
    add_dependencies(torch_free_tests ${target})
  endif()
  target_link_libraries(${target} PRIVATE ${ARG_DEPS} GTest::gtest GTest::gtest_main)
  target_compile_definitions(${target} PRIVATE
    IDM_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    IDM_SHARED_DIR="${PROJECT_SOURCE_DIR}/../shared"
    IDM_BINARY_DIR="${PROJECT_BINARY_DIR}")
  _idm_target_defaults(${target})
  if(NOT ARG_TIMEOUT)
    set(ARG_TIMEOUT 300)
  endif()
  if(IDM_SANITIZE)  # instrumented code runs ~2-3x slower
    math(EXPR ARG_TIMEOUT "${ARG_TIMEOUT} * 3")
  endif()
  include(GoogleTest)
  # One label per test, the NAME: gtest_discover_tests (CMake 3.25) writes a list value as
  # separate words, so a second label would become a property name and drop the TIMEOUT after
  # it. Further LABELS only document; select with a regex (`ctest -L reliability` matches
  # cli_reliability), and the torch-free set through torch_free_tests.regex (tests/CMakeLists.txt).
  gtest_discover_tests(${target}
    PROPERTIES LABELS "${ARG_NAME}" TIMEOUT ${ARG_TIMEOUT}
    DISCOVERY_TIMEOUT 60)
endfunction()

# idm_add_bench(NAME name SRCS a.cpp ... DEPS ...)
function(idm_add_bench)
  cmake_parse_arguments(ARG "" "NAME" "SRCS;DEPS" ${ARGN})
  set(target bench_${ARG_NAME})
  add_executable(${target} ${ARG_SRCS})
  target_link_libraries(${target} PRIVATE ${ARG_DEPS} benchmark::benchmark)
  target_compile_definitions(${target} PRIVATE
    IDM_SOURCE_DIR="${PROJECT_SOURCE_DIR}" IDM_SHARED_DIR="${PROJECT_SOURCE_DIR}/../shared")
  _idm_target_defaults(${target})
endfunction()
