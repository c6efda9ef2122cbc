# datasets/parquet: round trips, corrupt files, the real LeRobot sample (../shared), and the
# writer checked by an independent reader (hyparquet under node; skipped without them).
idm_add_test(NAME parquet
  SRCS parquet_roundtrip_test.cpp parquet_errors_test.cpp parquet_samples_test.cpp
    parquet_hyparquet_test.cpp
  DEPS idm::parquet nlohmann_json::nlohmann_json TORCH_FREE)
