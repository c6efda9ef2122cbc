idm_add_bench(NAME geometry SRCS bench_geometry.cpp DEPS idm::geometry)
idm_add_bench(NAME renderer SRCS bench_renderer.cpp DEPS idm::viz)
include(${CMAKE_CURRENT_SOURCE_DIR}/synth.cmake OPTIONAL)
