# datasets: episode formats (AgiBot World layout), episode index, synthetic benchmark. No torch.
find_package(HDF5 REQUIRED COMPONENTS C)

idm_add_library(NAME datasets
  SRCS
    episode_index.cpp
    episode.cpp
    agibot_camera.cpp
    agibot_reader.cpp
    agibot_writer.cpp
    hdf5_util.cpp
    npy.cpp
    window_dataset.cpp
  PUBLIC_DEPS idm::geometry
  PRIVATE_DEPS spdlog::spdlog ${OpenCV_LIBS} ${HDF5_C_LIBRARIES} Threads::Threads)
target_include_directories(idm_datasets PUBLIC ${OpenCV_INCLUDE_DIRS})
target_include_directories(idm_datasets PRIVATE ${HDF5_C_INCLUDE_DIRS})
target_compile_definitions(idm_datasets PRIVATE ${HDF5_C_DEFINITIONS})

# The synthetic truncation benchmark (idm synth): its sources join idm_datasets; it renders
# through viz (a lower layer).
include(${CMAKE_CURRENT_SOURCE_DIR}/synth.cmake OPTIONAL)
