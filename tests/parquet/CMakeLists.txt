# datasets/parquet: round trips, corrupt files, the real LeRobot sample (../shared), and the
# writer checked by an independent reader (hyparquet under node; skipped without them).
idm_add_test(NAME parquet
  SRCS parquet_roundtrip_test.cpp parquet_errors_test.cpp parquet_samples_test.cpp
    parquet_hyparquet_test.cpp
  DEPS idm::parquet nlohmann_json::nlohmann_json TORCH_FREE)
# Allocation bombs (issue 32): writer files edited to declare billions of values, refused
# before the reader allocates for them.
idm_add_test(NAME parquet_bounds SRCS parquet_bounds_test.cpp
  DEPS idm::parquet TORCH_FREE LABELS reliability)
