# datasets: episode formats (AgiBot World layout), episode index, synthetic benchmark. No torch.
idm_add_library(NAME datasets
  SRCS episode_index.cpp
  PUBLIC_DEPS idm::geometry
  PRIVATE_DEPS spdlog::spdlog)
