# common: what every library needs and nothing field-specific: InputError / IDM_ASSERT (error.h),
# atomic writes and path checks (io.h), writes the system refuses (io_error.h: IoError,
# CheckedFile), strict JSON field readers (json_fields.h), one job per output folder
# (output_lock.h), content hashes (file_hash.h), numbers in messages (number_format.h), the
# worker-thread loop (parallel_for.h). No Eigen, no OpenCV, no torch.
idm_add_library(NAME common
  SRCS
    error.cpp
    io.cpp
    io_error.cpp
    output_lock.cpp
    file_hash.cpp
    number_format.cpp
  PUBLIC_DEPS nlohmann_json::nlohmann_json Threads::Threads
  PRIVATE_DEPS spdlog::spdlog)
