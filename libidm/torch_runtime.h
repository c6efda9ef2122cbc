// What libtorch this build runs on, and device selection. No torch headers here: callers that
// only need to report or validate the device stay free of <torch/torch.h>.
#pragma once

#include <exception>
#include <string>

namespace idm {

struct TorchRuntimeInfo {
  std::string version;  ///< libtorch version, e.g. "1.13.1"
  bool cuda_available = false;
  int cuda_devices = 0;
  int intra_op_threads = 0;   ///< at::get_num_threads()
  std::string parallel_info;  ///< at::get_parallel_info() (OpenMP, BLAS, MKL-DNN)
};

TorchRuntimeInfo QueryTorchRuntime();

/// Validates a device spec: "auto" (cuda:0 when available, else cpu), "cpu", "cuda", "cuda:N".
/// Returns the canonical spec ("cpu" or "cuda:N"). Throws InputError(flag, ...) when CUDA is asked
/// for but unavailable, or the spec is malformed.
std::string ResolveDevice(const std::string& spec, const std::string& flag = "--device");

/// The message of an exception for a user: a libtorch c10::Error's without its C++ stack trace,
/// any other exception's what().
std::string ExceptionMessage(const std::exception& e);

/// The one-line reason of an exception from libtorch, for an InputError's "found": a c10::Error's
/// what_without_backtrace() (never its C++ stack trace), cut to its first line; for an error of
/// the TorchScript interpreter ("The following operation failed ..."), its last line (the
/// "RuntimeError: ..." that says what went wrong). Any other exception: its what(), cut likewise.
std::string TorchErrorReason(const std::exception& e);

}  // namespace idm
