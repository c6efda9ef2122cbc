# datasets: three libraries, none with torch.
#   formats/   episodes on disk (the AgiBot World layout: reader, writer, checks; episode index
#              CSV; .npy; HDF5 helpers), what a mask says (mask_values, mask_occupancy), the
#              predictions file every eval writes, front-to-back video decoding.
#   synth/     the synthetic truncation benchmark (renders through viz, writes through formats).
#   training/  the training window pipeline (window_dataset.h) over formats' episodes.
add_subdirectory(formats)
add_subdirectory(synth)
add_subdirectory(training)
# perturb/   generated-video artifacts over a dataset (`idm perturb`), on formats and synth.
add_subdirectory(perturb)
# parquet/   Parquet files without Arrow (LeRobot data/*.parquet), on libthrift/snappy/zstd/zlib.
add_subdirectory(parquet)
