# formats: episodes and the files around them, as read and written on disk. No torch, no GL.
find_package(HDF5 REQUIRED COMPONENTS C)

idm_add_library(NAME formats
  SRCS
    episode_index.cpp
    episode.cpp
    agibot_camera.cpp
    agibot_reader.cpp
    agibot_writer.cpp
    hdf5_util.cpp
    npy.cpp
    mask_values.cpp
    mask_occupancy.cpp
    predictions.cpp
    sequential_video.cpp
    episode_source.cpp
    agibot_source.cpp
    dataset_summary.cpp
    lerobot.cpp
    lerobot_source.cpp
    lerobot_writer.cpp
    dataset_show.cpp
    body_joints.cpp
    mask_writer.cpp
  PUBLIC_DEPS idm::geometry ${OpenCV_LIBS}
  PRIVATE_DEPS idm::parquet spdlog::spdlog ${HDF5_C_LIBRARIES})
target_include_directories(idm_formats PUBLIC ${OpenCV_INCLUDE_DIRS})
target_include_directories(idm_formats PRIVATE ${HDF5_C_INCLUDE_DIRS})
target_compile_definitions(idm_formats PRIVATE ${HDF5_C_DEFINITIONS})
