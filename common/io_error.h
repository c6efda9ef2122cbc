// Writes the system refuses (a full disk, a file larger than `ulimit -f` allows, a quota, an I/O
// error): the IoError they throw, and a file writer that checks every result.
//
// Every atomic write of io.h goes through here: WriteFileAtomic writes with CheckedFile, and
// WriteAtomicWith turns an IoError naming its temporary, or a std::filesystem error of a full
// disk (ENOSPC, EFBIG, EDQUOT; EIO, which copy_file reports for a short copy), into an IoError
// naming the final file, after removing the temporary. So a failed write never leaves a temporary
// or a cut file under its final name.
#pragma once

#include <cstddef>
#include <iosfwd>
#include <stdexcept>
#include <string>

namespace idm {

/// A write (or read) the system refused. what() reads "<file>: expected <expected>, found
/// <reason>", e.g. "out/predictions.h5: expected space to write, found no space left on device".
/// Not an InputError: it is no fault of one input, so a loop that skips a bad episode stops on
/// it. The CLI prints it and exits 1.
class IoError : public std::runtime_error {
 public:
  IoError(std::string file, std::string expected, std::string reason);
  /// From an errno value: expected "space to write" for ENOSPC, EFBIG and EDQUOT, else "a
  /// writable file"; the reason is strerror's text with a lower-case first letter ("file too
  /// large", "no space left on device").
  IoError(std::string file, int errno_value);

  const std::string& file() const { return file_; }
  const std::string& expected() const { return expected_; }
  const std::string& reason() const { return reason_; }

 private:
  std::string file_, expected_, reason_;
};

/// Throws IoError(file, errno_value).
[[noreturn]] void ThrowIoError(const std::string& file, int errno_value);

/// A file written through one descriptor with every result checked: short writes are continued,
/// the first failure is kept and later writes are skipped, and Close() throws IoError(path,
/// errno). For writers that stream into a temporary of WriteAtomicWith and must not see an
/// exception mid-stream (libtorch's archive writer). Not atomic by itself.
class CheckedFile {
 public:
  /// Creates or truncates `path`; throws IoError when it cannot be opened for writing.
  explicit CheckedFile(std::string path);
  ~CheckedFile();  ///< closes without a check (after a failure elsewhere)
  CheckedFile(const CheckedFile&) = delete;
  CheckedFile& operator=(const CheckedFile&) = delete;

  /// Appends `size` bytes; never throws. Returns false once a write has failed.
  bool Write(const void* data, size_t size);
  /// Flushes the file to the device (fsync); never throws. Returns false once anything failed.
  bool Sync();
  /// Closes the file; throws IoError(path, errno) for the first failed write, sync or the close.
  void Close();

 private:
  std::string path_;
  int fd_ = -1;
  int error_ = 0;  ///< errno of the first failure
};

/// Writes `size` bytes to `path` (created or truncated) through a CheckedFile; throws IoError.
/// Not atomic: for the temporary path of WriteAtomicWith.
void WriteBytes(const std::string& path, const void* data, size_t size);

/// Copies the file `from` to `to` (created or truncated) through a CheckedFile, so a full disk
/// is reported with its errno (std::filesystem::copy_file reports a short copy as an I/O
/// error). Throws InputError when `from` cannot be read, IoError when `to` cannot be written.
void CopyFileChecked(const std::string& from, const std::string& to);

/// Throws IoError(path, errno) when `stream` has failed, with EIO when errno names no cause: for
/// a log appended through an std::ofstream (set errno to 0 before opening it, so that the errno
/// seen is the failed write's).
void CheckStreamWrite(const std::ostream& stream, const std::string& path);

}  // namespace idm
