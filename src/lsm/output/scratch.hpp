#pragma once
// Scratch folders: files no one keeps (the copies of a run folder that ranks other than 0 write,
// calibration probes). A folder is removed with its ScratchDir (also when an exception unwinds);
// under mpirun it is made inside the launcher's job session directory, which mpirun removes when
// the job ends however its ranks ended (killed, aborted); alone, in the temp directory, where the
// scratch folders of processes that no longer run are removed first (a killed run's).
#include <filesystem>
#include <string_view>

namespace lsm {

class ScratchDir {
 public:
  // An empty folder named after `what` and this process.
  explicit ScratchDir(std::string_view what);
  ~ScratchDir();
  ScratchDir(const ScratchDir&) = delete;
  ScratchDir& operator=(const ScratchDir&) = delete;
  const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
};

// Where scratch folders go: the launcher's session directory under mpirun, else the temp directory.
std::filesystem::path scratch_parent();

// Removes the scratch folders in `parent` of processes that no longer run; returns how many.
int remove_stale_scratch(const std::filesystem::path& parent);

}  // namespace lsm
