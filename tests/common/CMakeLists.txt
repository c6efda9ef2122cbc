# common/: InputError formatting, atomic writes, the output-folder lock.
idm_add_test(NAME common SRCS error_test.cpp output_lock_test.cpp DEPS idm::common
  TORCH_FREE)

# number_format.h: numbers in messages with every digit they need.
idm_add_test(NAME number_format SRCS number_format_test.cpp DEPS idm::common TORCH_FREE)

# Atomic writes on a full disk (RLIMIT_FSIZE with SIGXFSZ ignored, /dev/full).
idm_add_test(NAME io_diskfull SRCS io_diskfull_test.cpp DEPS idm::common TORCH_FREE)
