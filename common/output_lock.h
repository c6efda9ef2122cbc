// An exclusive lock on an output folder for the life of the job that writes it (idm train,
// pretrain, synth, eval, annotate): a second job into the same folder fails at once with an
// InputError naming the folder and the job that holds it, instead of both running and replacing
// each other's files.
//
// The lock is flock(2) on FOLDER/.idm.lock, so the kernel drops it when the process dies (no
// stale lock after kill -9: the next job takes the leftover file over). The file holds the
// holder's pid, job and start time (for the message) and is removed when the lock is released
// normally. Taking it checks that the locked file is still the one at the path (a job releasing
// it unlinks the file first), so two jobs can never both hold a lock on the same folder.
#pragma once

#include <string>
#include <vector>

namespace idm {

class OutputLock {
 public:
  /// The lock file's default name inside a locked folder.
  static constexpr const char* kFileName = ".idm.lock";

  /// Creates `folder` when missing, then takes its lock. Throws InputError(folder, "lock",
  /// "a folder no other job is writing", "in use by <job> (pid P, since T)") when another
  /// OutputLock (in this process or another) holds it, and InputError for a folder that cannot
  /// be created or a lock file that cannot be opened.
  /// `name`: the lock file's name, for jobs that share a folder by parts (annotate's shards
  /// each lock their own: ".idm.lock.shard-0003-of-0010").
  OutputLock(const std::string& folder, const std::string& job,
             const std::string& name = kFileName);
  ~OutputLock();
  OutputLock(const OutputLock&) = delete;
  OutputLock& operator=(const OutputLock&) = delete;

  const std::string& path() const { return path_; }  ///< FOLDER/.idm.lock

 private:
  std::string path_;
  int fd_ = -1;
};

/// Removes the temporaries of atomic writes (common/io.h: ".NAME.tmp.PID.N") that a killed job
/// left directly in `folder` (not below it). Only while holding the folder's OutputLock: another
/// job's temporaries are then not there. With `of_file`, only that file's (".<of_file>.tmp.*"),
/// for a folder other jobs write into as well. Returns how many were removed.
int RemoveTemporaries(const std::string& folder, const std::string& of_file = "");

/// Refuses an output folder that lies inside one of `inputs` or holds one of them (symbolic
/// links and ".." resolved; paths that do not exist yet compared by their absolute, normalised
/// form): InputError(source, field, "an output folder outside <input> (and not holding it)",
/// out). Empty inputs are skipped.
void CheckOutputApartFromInputs(const std::string& out, const std::vector<std::string>& inputs,
                                const std::string& source, const std::string& field);

}  // namespace idm
