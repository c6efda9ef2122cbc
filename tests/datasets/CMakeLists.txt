idm_add_test(NAME datasets
  SRCS
    episode_index_test.cpp
    episode_roundtrip_test.cpp
    episode_errors_test.cpp
    agibot_samples_test.cpp
    npy_test.cpp
  DEPS idm::formats ${OpenCV_LIBS} TORCH_FREE)
# The synthetic benchmark end to end (small runs at 64x64), trajectories, mask corruption.
idm_add_test(NAME synth SRCS synth_test.cpp trajectory_test.cpp mask_corruption_test.cpp
  DEPS idm::synth TORCH_FREE)
# idm perturb: each kind's amount, masks following warps and drops, determinism, resume, bad input.
idm_add_test(NAME perturb SRCS perturb_test.cpp DEPS idm::perturb ${OpenCV_LIBS} TORCH_FREE)
# The feature cache's augmented views: the training mask augmentation and the per-frame view,
# colour and blur augmentation (issue 27).
idm_add_test(NAME augment_views SRCS augment_views_test.cpp
  DEPS idm::synth idm::training ${OpenCV_LIBS} TORCH_FREE)
idm_add_test(NAME windows SRCS window_dataset_test.cpp DEPS idm::training ${OpenCV_LIBS} TORCH_FREE)
# The dataset interface: OpenDataset, its errors, and a format the test registers (read by the
# window pipeline: the recipe of docs/EXTENDING.md).
idm_add_test(NAME episode_source SRCS episode_source_test.cpp DEPS idm::training ${OpenCV_LIBS} TORCH_FREE)
# LeRobot v2.0/v2.1/v3.0 behind the dataset interface: the real A2D sample (skips without
# ../shared) and datasets the test writes with parquet::Writer and mp4v.
idm_add_test(NAME lerobot SRCS lerobot_test.cpp DEPS idm::formats idm::parquet ${OpenCV_LIBS} TORCH_FREE)
idm_add_test(NAME predictions SRCS predictions_test.cpp DEPS idm::diagnostics ${OpenCV_LIBS} TORCH_FREE)
idm_add_test(NAME mask_occupancy SRCS mask_occupancy_test.cpp DEPS idm::diagnostics ${OpenCV_LIBS} TORCH_FREE)
idm_add_test(NAME fuzz_regression SRCS fuzz_regression_test.cpp DEPS idm::formats ${OpenCV_LIBS} TORCH_FREE)
# Paths and indices from LeRobot data files kept inside the dataset, splits and dangling file
# indices (issue 32; tests/datasets/hostile_lerobot.h makes the datasets).
idm_add_test(NAME lerobot_paths SRCS lerobot_paths_test.cpp
  DEPS idm::formats idm::parquet ${OpenCV_LIBS} TORCH_FREE)
# info.json shapes, names and integers, and v3 from_timestamp values that could make the reader
# allocate per element or compute undefined frames (issue 32).
idm_add_test(NAME lerobot_info_bounds SRCS lerobot_info_bounds_test.cpp
  DEPS idm::formats idm::parquet TORCH_FREE LABELS reliability)

# The HDF5 and video writers on a full disk (RLIMIT_FSIZE with SIGXFSZ ignored).
idm_add_test(NAME hdf5_diskfull SRCS hdf5_diskfull_test.cpp DEPS idm::formats ${OpenCV_LIBS}
  TORCH_FREE)
