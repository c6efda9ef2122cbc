idm_add_bench(NAME geometry SRCS bench_geometry.cpp DEPS idm::geometry)
idm_add_bench(NAME renderer SRCS bench_renderer.cpp DEPS idm::viz)
idm_add_bench(NAME synth SRCS bench_synth.cpp DEPS idm::synth)
idm_add_bench(NAME overlay SRCS bench_overlay.cpp DEPS idm::viz)
idm_add_bench(NAME perturb SRCS bench_perturb.cpp DEPS idm::perturb ${OpenCV_LIBS})
idm_add_bench(NAME parquet SRCS bench_parquet.cpp DEPS idm::parquet idm::formats)
idm_add_bench(NAME occupancy SRCS bench_occupancy.cpp DEPS idm::diagnostics ${OpenCV_LIBS})
idm_add_bench(NAME masks SRCS bench_masks.cpp DEPS idm::diagnostics ${OpenCV_LIBS})
idm_add_bench(NAME orient_geomerr SRCS bench_orient_geomerr.cpp DEPS idm::diagnostics ${OpenCV_LIBS})
idm_add_bench(NAME idm SRCS bench_idm.cpp DEPS idm::libidm ${TORCH_LIBRARIES})
target_compile_options(bench_idm PRIVATE ${TORCH_CXX_FLAGS})
idm_add_bench(NAME feature_cache SRCS bench_feature_cache.cpp DEPS idm::libidm ${TORCH_LIBRARIES})
target_compile_options(bench_feature_cache PRIVATE ${TORCH_CXX_FLAGS})
# PyTorch peer (bench/peers/README.md): export + timing + equality check against the Python model.
idm_add_bench(NAME peer_reference SRCS peer_reference.cpp
  DEPS idm::libidm ${TORCH_LIBRARIES} CLI11::CLI11)
target_compile_options(bench_peer_reference PRIVATE ${TORCH_CXX_FLAGS})
if(IDM_BUILD_TESTS)
  add_test(NAME peer_equality
    COMMAND bench_peer_reference --check --threads 2 --batch 2
            --out ${CMAKE_CURRENT_BINARY_DIR}/peer_check
            --peer ${CMAKE_CURRENT_SOURCE_DIR}/peers/stableidm_peer.py --python /usr/bin/python3)
  set_tests_properties(peer_equality PROPERTIES LABELS peer SKIP_RETURN_CODE 77 TIMEOUT 120)
endif()
# RESULTS.md writer of bench/reproduce_tables.sh (no torch: it reads the run folders' outputs).
add_executable(reproduce_results reproduce_results.cpp)
target_link_libraries(reproduce_results PRIVATE idm::diagnostics idm::model_registry CLI11::CLI11)
set_target_properties(reproduce_results PROPERTIES RUNTIME_OUTPUT_DIRECTORY "${PROJECT_BINARY_DIR}/bin")
if(IDM_BUILD_TESTS)
  # The whole table pipeline (not its numbers): tiny data, tiny models, then every section of
  # RESULTS.md with its floor row (bench/reproduce_quick_test.sh).
  add_test(NAME reproduce_tables_quick
    COMMAND bash ${PROJECT_SOURCE_DIR}/bench/reproduce_quick_test.sh
            ${CMAKE_CURRENT_BINARY_DIR}/reproduce_quick $<TARGET_FILE:idm>
            $<TARGET_FILE:reproduce_results>)
  set_tests_properties(reproduce_tables_quick PROPERTIES LABELS bench TIMEOUT 900)
  # The levers table (issue 27) end to end on tiny data: floor row, seed spread, DFA columns,
  # a rerun that redoes nothing (bench/levers_quick_test.sh).
  add_test(NAME levers_quick
    COMMAND bash ${PROJECT_SOURCE_DIR}/bench/levers_quick_test.sh
            ${CMAKE_CURRENT_BINARY_DIR}/levers_quick $<TARGET_FILE:idm>)
  set_tests_properties(levers_quick PROPERTIES LABELS bench TIMEOUT 600)
endif()
