# datasets: episode formats (AgiBot World layout), episode index, synthetic benchmark. No torch.
idm_add_library(NAME datasets
  SRCS episode_index.cpp
  PUBLIC_DEPS idm::geometry
  PRIVATE_DEPS spdlog::spdlog)

# The synthetic truncation benchmark (idm synth): its sources join idm_datasets; it renders
# through viz (a lower layer).
include(${CMAKE_CURRENT_SOURCE_DIR}/synth.cmake OPTIONAL)
