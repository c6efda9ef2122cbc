# diagnostics: what is computed from `idm eval` outputs (predictions.h5, metrics.json) and the
# dataset, for figures, notebooks and tests. No torch. This slice holds the paper's figures
# (figures.h, `idm figures`), the paper's metrics (metrics.h, also used by libidm's eval), link
# orientation from masks and geometric truncation (PCL, CGAL, viz depth).
idm_add_library(NAME diagnostics
  SRCS
    figure_common.cpp
    eval_input.cpp
    figures_bars.cpp
    figures_occupancy.cpp
    figures_episode.cpp
    figures_gallery.cpp
    overlay_pipeline.cpp
    render_episode.cpp
    report.cpp
    report_episodes.cpp
    make_figures.cpp
    robustness.cpp
    metrics.cpp
    link_orientation.cpp
    geometric_truncation.cpp
    episode_fps.cpp
    occupancy_report.cpp
    smoothness_report.cpp
    geomerr.cpp
    orient_report.cpp
    dfa_weight_stats.cpp
    kinematic_masks.cpp
    joint_sensitivity.cpp
    robot_over_frame.cpp
  PUBLIC_DEPS idm::formats idm::viz idm::geometry ${OpenCV_LIBS}
  PRIVATE_DEPS spdlog::spdlog)
find_package(PCL 1.10 REQUIRED COMPONENTS common filters)
target_include_directories(idm_diagnostics SYSTEM PRIVATE ${PCL_INCLUDE_DIRS})
target_link_libraries(idm_diagnostics PRIVATE ${PCL_LIBRARIES} CGAL::CGAL)
