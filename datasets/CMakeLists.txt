# datasets: episode formats (AgiBot World layout), episode index, training window pipeline and
# the synthetic truncation benchmark (renders through viz, a lower layer). No torch.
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
    trajectory.cpp
    mask_corruption.cpp
    synth_scene.cpp
    synth_tasks.cpp
    synth.cpp
    mask_occupancy.cpp
    mask_values.cpp
    geometric_truncation.cpp
    link_orientation.cpp
    predictions.cpp
    metrics.cpp
    sequential_video.cpp
  PUBLIC_DEPS idm::geometry idm::viz
  PRIVATE_DEPS spdlog::spdlog ${OpenCV_LIBS} ${HDF5_C_LIBRARIES} Threads::Threads)
target_include_directories(idm_datasets PUBLIC ${OpenCV_INCLUDE_DIRS})
target_include_directories(idm_datasets PRIVATE ${HDF5_C_INCLUDE_DIRS})
target_compile_definitions(idm_datasets PRIVATE ${HDF5_C_DEFINITIONS})
# Geometric truncation (geometric_truncation.cpp): CGAL samples the link surfaces, PCL evens the
# samples out (UniformSampling).
find_package(PCL 1.10 REQUIRED COMPONENTS common filters)
target_include_directories(idm_datasets SYSTEM PRIVATE ${PCL_INCLUDE_DIRS})
target_link_libraries(idm_datasets PRIVATE ${PCL_LIBRARIES} CGAL::CGAL)
