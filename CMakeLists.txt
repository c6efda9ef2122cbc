cmake_minimum_required(VERSION 3.22)
project(StableIDMToolkit VERSION 0.1.0 LANGUAGES C CXX)

# ---- Global settings ---------------------------------------------------------------------------
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(IDM_BUILD_TESTS "Build the GoogleTest suite" ON)
option(IDM_BUILD_BENCH "Build the Google Benchmark suite" ON)
option(IDM_USE_CCACHE "Use ccache when it is installed" ON)
option(IDM_WARNINGS_AS_ERRORS "Treat compiler warnings as errors" OFF)
# Sanitizers for every project target (scripts/test.sh --sanitize): ON or a list such as
# "address;undefined". Fuzz targets (fuzz/, clang only): scripts/fuzz.sh.
set(IDM_SANITIZE "" CACHE STRING "Sanitizers on every project target: ON (= address;undefined) or a list")
option(IDM_FUZZ "Build only the libFuzzer targets in fuzz/ (clang) and the libraries they use" OFF)

list(APPEND CMAKE_MODULE_PATH "${CMAKE_CURRENT_SOURCE_DIR}/cmake")
include(IdmHelpers)
idm_setup_ccache()
idm_setup_sanitizers()

# ---- Dependencies (Debian packages; see scripts/setup.sh) --------------------------------------
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(nlohmann_json 3 REQUIRED)
find_package(spdlog REQUIRED)
find_package(CLI11 REQUIRED)
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc imgcodecs videoio)
find_package(assimp REQUIRED)
find_package(urdfdom REQUIRED)
find_package(CGAL REQUIRED)
find_package(octomap REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(EPOXY REQUIRED IMPORTED_TARGET epoxy)
find_package(Threads REQUIRED)

# IDM_FUZZ: only fuzz/ (scripts/fuzz.sh), which builds the reader sources of geometry/ and
# datasets/ it fuzzes (no torch, no GL).
if(IDM_FUZZ)
  idm_setup_fuzzing()
  enable_testing()  # the readers' unit tests under the same sanitizers (fuzz/CMakeLists.txt)
  add_subdirectory(fuzz)
  return()
endif()

# libtorch: Debian's libtorch-dev by default; a user's own (e.g. CUDA) build through -DTorch_DIR=...
find_package(Torch REQUIRED)

# ---- Libraries (layers bottom to top: geometry -> viz -> datasets -> diagnostics -> libidm ->
# apps) ------------------------------------------------------------------------------------------
add_subdirectory(common)
add_subdirectory(geometry)
add_subdirectory(viz)
add_subdirectory(datasets)
add_subdirectory(diagnostics)
add_subdirectory(sim)  # MuJoCo replay (idm replay), on formats and geometry
add_subdirectory(libidm)
add_subdirectory(apps)

if(IDM_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  add_subdirectory(tests)
endif()

add_subdirectory(notebooks_cpp)

if(IDM_BUILD_BENCH)
  find_package(benchmark REQUIRED)
  add_subdirectory(bench)
endif()
