# diagnostics: what is computed from `idm eval` outputs (predictions.h5, metrics.json) and the
# dataset, for figures, notebooks and tests. No torch. This slice holds the paper's figures
# (figures.h, `idm figures`); occupancy, orientation and the metrics are still in datasets/.
idm_add_library(NAME diagnostics
  SRCS
    figure_common.cpp
    eval_input.cpp
    figures_bars.cpp
    figures_occupancy.cpp
    figures_episode.cpp
    figures_gallery.cpp
    make_figures.cpp
  PUBLIC_DEPS idm::datasets idm::viz idm::geometry ${OpenCV_LIBS}
  PRIVATE_DEPS spdlog::spdlog)
