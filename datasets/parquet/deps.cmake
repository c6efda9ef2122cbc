# What datasets/parquet compiles and links, for its CMakeLists.txt and for fuzz/CMakeLists.txt
# (the fuzz build compiles the same sources itself, instrumented). Debian packages: libthrift-dev,
# libsnappy-dev, libzstd-dev, zlib1g-dev (scripts/setup.sh).
include_guard(GLOBAL)
find_package(Snappy CONFIG REQUIRED)
find_package(zstd CONFIG REQUIRED)
find_package(ZLIB REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(IDM_THRIFT REQUIRED IMPORTED_TARGET GLOBAL thrift)
# Imported targets are visible in this directory only unless made global; the tests, benches and
# fuzzers that link idm::parquet live elsewhere.
foreach(t Snappy::snappy zstd::libzstd_shared ZLIB::ZLIB)
  get_target_property(idm_global ${t} IMPORTED_GLOBAL)
  if(NOT idm_global)
    set_target_properties(${t} PROPERTIES IMPORTED_GLOBAL TRUE)
  endif()
endforeach()
set(IDM_PARQUET_DEPS PkgConfig::IDM_THRIFT Snappy::snappy zstd::libzstd_shared ZLIB::ZLIB)
set(IDM_PARQUET_SOURCES
  ${CMAKE_CURRENT_LIST_DIR}/reader.cpp
  ${CMAKE_CURRENT_LIST_DIR}/writer.cpp
  ${CMAKE_CURRENT_LIST_DIR}/internal/thrift_io.cpp
  ${CMAKE_CURRENT_LIST_DIR}/internal/rle.cpp
  ${CMAKE_CURRENT_LIST_DIR}/internal/codec.cpp)
