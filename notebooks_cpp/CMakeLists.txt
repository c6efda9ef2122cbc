# Literate C++ notebooks (notebooks_cpp/README.md): one program per result of the paper, each
# using the public API only. `ctest -L notebooks` runs every one at its tiny default.

# idm_add_notebook(NAME nb_x SRCS nb_x.cpp [TORCH])
function(idm_add_notebook)
  cmake_parse_arguments(ARG "TORCH" "NAME" "SRCS" ${ARGN})
  add_executable(${ARG_NAME} ${ARG_SRCS})
  target_link_libraries(${ARG_NAME} PRIVATE idm::libidm idm::synth idm::diagnostics idm::viz idm::geometry
    CLI11::CLI11 spdlog::spdlog nlohmann_json::nlohmann_json ${OpenCV_LIBS})
  if(ARG_TORCH)
    # Only the DFA-extension notebook needs libtorch's headers (it defines a torch module).
    target_link_libraries(${ARG_NAME} PRIVATE ${TORCH_LIBRARIES})
    target_compile_options(${ARG_NAME} PRIVATE ${TORCH_CXX_FLAGS})
  endif()
  target_compile_options(${ARG_NAME} PRIVATE
    $<$<CXX_COMPILER_ID:GNU,Clang>:-Wall -Wextra -Wno-unused-parameter>)
  set_target_properties(${ARG_NAME} PROPERTIES RUNTIME_OUTPUT_DIRECTORY "${PROJECT_BINARY_DIR}/bin")
  if(IDM_BUILD_TESTS)
    # The tiny default, into a fresh folder of the build tree.
    add_test(NAME notebook_${ARG_NAME}
      COMMAND ${ARG_NAME} --clean --out "${CMAKE_CURRENT_BINARY_DIR}/out/${ARG_NAME}")
    set_tests_properties(notebook_${ARG_NAME} PROPERTIES LABELS notebooks TIMEOUT 300)
  endif()
endfunction()

idm_add_notebook(NAME nb_occupancy_split SRCS nb_occupancy_split.cpp)
idm_add_notebook(NAME nb_table1 SRCS nb_table1.cpp)
idm_add_notebook(NAME nb_table2 SRCS nb_table2.cpp)
idm_add_notebook(NAME nb_dfa_orientation SRCS nb_dfa_orientation.cpp)
idm_add_notebook(NAME nb_smoothness SRCS nb_smoothness.cpp)
idm_add_notebook(NAME nb_render SRCS nb_render.cpp)
idm_add_notebook(NAME nb_extend_dfa SRCS nb_extend_dfa.cpp TORCH)

# Every paper figure through diagnostics/figures.h; a second test checks that `idm figures` on the
# notebook's evals writes the same .dat bytes as the notebook's builders.
idm_add_notebook(NAME nb_figures SRCS nb_figures.cpp)
target_link_libraries(nb_figures PRIVATE idm::diagnostics)
if(IDM_BUILD_TESTS)
  set_tests_properties(notebook_nb_figures PROPERTIES FIXTURES_SETUP nb_figures_out)
  add_test(NAME notebook_nb_figures_same_as_cli
    COMMAND bash "${PROJECT_SOURCE_DIR}/tests/diagnostics/nb_figures_vs_cli.sh" $<TARGET_FILE:idm>
      "${CMAKE_CURRENT_BINARY_DIR}/out/nb_figures")
  set_tests_properties(notebook_nb_figures_same_as_cli PROPERTIES
    FIXTURES_REQUIRED nb_figures_out LABELS "notebooks;diagnostics" TIMEOUT 300)
endif()
