idm_add_bench(NAME geometry SRCS bench_geometry.cpp DEPS idm::geometry)
idm_add_bench(NAME renderer SRCS bench_renderer.cpp DEPS idm::viz)
idm_add_bench(NAME synth SRCS bench_synth.cpp DEPS idm::datasets)
