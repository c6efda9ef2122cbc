# common/: InputError formatting, atomic writes, the output-folder lock.
idm_add_test(NAME common SRCS error_test.cpp output_lock_test.cpp DEPS idm::common
  TORCH_FREE)

# number_format.h: numbers in messages with every digit they need.
idm_add_test(NAME number_format SRCS number_format_test.cpp DEPS idm::common TORCH_FREE)
