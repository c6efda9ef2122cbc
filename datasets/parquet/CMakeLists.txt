# parquet: Parquet files without Arrow (parquet.h): the reader and writer LeRobot datasets need,
# on Debian's libthrift (compact protocol), libsnappy, libzstd and zlib. No torch, no OpenCV.
include(${CMAKE_CURRENT_SOURCE_DIR}/deps.cmake)
idm_add_library(NAME parquet
  SRCS ${IDM_PARQUET_SOURCES}
  PUBLIC_DEPS idm::common
  PRIVATE_DEPS ${IDM_PARQUET_DEPS})
