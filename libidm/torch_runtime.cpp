#include "libidm/torch_runtime.h"

#include <ATen/Parallel.h>
#include <c10/util/Exception.h>
#include <torch/cuda.h>
#include <torch/version.h>

#include <sstream>
#include <vector>

#include "common/error.h"

namespace idm {

TorchRuntimeInfo QueryTorchRuntime() {
  TorchRuntimeInfo info;
  info.version = TORCH_VERSION;
  info.cuda_available = torch::cuda::is_available();
  info.cuda_devices = info.cuda_available ? static_cast<int>(torch::cuda::device_count()) : 0;
  info.intra_op_threads = at::get_num_threads();
  info.parallel_info = at::get_parallel_info();
  return info;
}

std::string ResolveDevice(const std::string& spec, const std::string& flag) {
  const bool cuda = torch::cuda::is_available();
  if (spec == "auto") return cuda ? "cuda:0" : "cpu";
  if (spec == "cpu") return "cpu";
  if (spec == "cuda" || spec.rfind("cuda:", 0) == 0) {
    int index = 0;
    if (spec.size() > 5) {
      const std::string digits = spec.substr(5);
      if (digits.empty() || digits.find_first_not_of("0123456789") != std::string::npos) {
        ThrowInputError(flag, "", "auto, cpu, cuda or cuda:N", "'" + spec + "'");
      }
      index = std::stoi(digits);
    }
    if (!cuda) {
      ThrowInputError(
          flag, "",
          "a device this libtorch can use (it was built without CUDA or no GPU is visible; "
          "build against a CUDA libtorch with -DTorch_DIR=...)",
          "'" + spec + "'");
    }
    const int count = static_cast<int>(torch::cuda::device_count());
    if (index >= count) {
      ThrowInputError(flag, "", "cuda:0 .. cuda:" + std::to_string(count - 1), "'" + spec + "'");
    }
    return "cuda:" + std::to_string(index);
  }
  ThrowInputError(flag, "", "auto, cpu, cuda or cuda:N", "'" + spec + "'");
}

std::string ExceptionMessage(const std::exception& e) {
  if (const auto* c10 = dynamic_cast<const c10::Error*>(&e)) return c10->what_without_backtrace();
  return e.what();
}

std::string TorchErrorReason(const std::exception& e) {
  std::istringstream text(ExceptionMessage(e));
  std::vector<std::string> lines;
  for (std::string line; std::getline(text, line);) {
    const size_t b = line.find_first_not_of(" \t\r"), end = line.find_last_not_of(" \t\r");
    if (b != std::string::npos) lines.push_back(line.substr(b, end - b + 1));
  }
  if (lines.empty()) return "an error without a message";
  return lines.front().rfind("The following operation failed", 0) == 0 ? lines.back()
                                                                       : lines.front();
}

}  // namespace idm
