#include "common/io_error.h"

#include <fcntl.h>
#include <unistd.h>

#include <cctype>
#include <cerrno>
#include <cstring>
#include <ostream>
#include <vector>

#include "common/error.h"

namespace idm {
namespace {
std::string ErrnoText(int e) {
  std::string text = std::strerror(e);
  if (!text.empty()) text[0] = static_cast<char>(std::tolower(static_cast<unsigned char>(text[0])));
  return text;
}
}  // namespace

IoError::IoError(std::string file, std::string expected, std::string reason)
    : std::runtime_error(file + ": expected " + expected + ", found " + reason),
      file_(std::move(file)),
      expected_(std::move(expected)),
      reason_(std::move(reason)) {}

IoError::IoError(std::string file, int errno_value)
    : IoError(std::move(file),
              errno_value == ENOSPC || errno_value == EFBIG || errno_value == EDQUOT
                  ? "space to write"
                  : "a writable file",
              ErrnoText(errno_value)) {}

void ThrowIoError(const std::string& file, int errno_value) { throw IoError(file, errno_value); }

CheckedFile::CheckedFile(std::string path) : path_(std::move(path)) {
  fd_ = ::open(path_.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0666);
  if (fd_ < 0) ThrowIoError(path_, errno);
}

CheckedFile::~CheckedFile() {
  if (fd_ >= 0) ::close(fd_);
}

bool CheckedFile::Write(const void* data, size_t size) {
  const char* p = static_cast<const char*>(data);
  while (error_ == 0 && size > 0) {
    const ssize_t n = ::write(fd_, p, size);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      error_ = n < 0 ? errno : EIO;
      break;
    }
    p += n;
    size -= static_cast<size_t>(n);
  }
  return error_ == 0;
}

bool CheckedFile::Sync() {
  if (error_ == 0 && fd_ >= 0 && ::fsync(fd_) != 0) error_ = errno;
  return error_ == 0;
}

void CheckedFile::Close() {
  if (fd_ < 0) return;
  const int closed = ::close(fd_);
  fd_ = -1;
  if (error_ == 0 && closed != 0) error_ = errno;
  if (error_ != 0) ThrowIoError(path_, error_);
}

void WriteBytes(const std::string& path, const void* data, size_t size) {
  CheckedFile out(path);
  out.Write(data, size);
  out.Close();
}

void CopyFileChecked(const std::string& from, const std::string& to) {
  const int in = ::open(from.c_str(), O_RDONLY | O_CLOEXEC);
  if (in < 0) ThrowInputError(from, "", "a readable file", ErrnoText(errno));
  CheckedFile out(to);
  std::vector<char> buf(size_t{1} << 20);
  while (true) {
    const ssize_t n = ::read(in, buf.data(), buf.size());
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) {
      const int err = errno;
      ::close(in);
      ThrowInputError(from, "", "a readable file", ErrnoText(err));
    }
    if (n == 0 || !out.Write(buf.data(), static_cast<size_t>(n))) break;
  }
  ::close(in);
  out.Close();
}

void CheckStreamWrite(const std::ostream& stream, const std::string& path) {
  const int err = errno;
  if (!stream) ThrowIoError(path, err != 0 ? err : EIO);
}

}  // namespace idm
