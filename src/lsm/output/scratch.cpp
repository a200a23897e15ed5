#include "lsm/output/scratch.hpp"

#include <signal.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstdlib>
#include <string>
#include <fmt/format.h>

#include "lsm/core/error.hpp"

namespace lsm {
namespace fs = std::filesystem;

namespace {
constexpr std::string_view prefix = "lsm-scratch-";  // then the pid, '-', what, '-', a counter

// The pid in a scratch folder's name, or 0 when the name is not one.
pid_t owner_pid(const std::string& name) {
  if (name.compare(0, prefix.size(), prefix) != 0) return 0;
  const char* digits = name.c_str() + prefix.size();
  char* end = nullptr;
  const long pid = std::strtol(digits, &end, 10);
  return end != digits && *end == '-' && pid > 0 ? static_cast<pid_t>(pid) : 0;
}

bool running(pid_t pid) { return ::kill(pid, 0) == 0 || errno != ESRCH; }
}  // namespace

fs::path scratch_parent() {
  // OpenMPI's per-job session directory (orte), or the PMIx server's: both deleted by the launcher.
  for (const char* var : {"OMPI_MCA_orte_jobfam_session_dir", "PMIX_SERVER_TMPDIR"}) {
    std::error_code ec;
    if (const char* v = std::getenv(var); v && *v && fs::is_directory(v, ec)) return v;
  }
  return fs::temp_directory_path();
}

int remove_stale_scratch(const fs::path& parent) {
  int removed = 0;
  std::error_code ec;
  for (fs::directory_iterator it(parent, ec), end; !ec && it != end; it.increment(ec)) {
    const pid_t pid = owner_pid(it->path().filename().string());
    if (pid == 0 || pid == ::getpid() || running(pid)) continue;
    std::error_code rm;
    if (fs::remove_all(it->path(), rm) > 0 && !rm) ++removed;
  }
  return removed;
}

ScratchDir::ScratchDir(std::string_view what) {
  static std::atomic<int> made{0};
  const fs::path parent = scratch_parent();
  remove_stale_scratch(parent);
  path_ = parent / fmt::format("{}{}-{}-{}", prefix, ::getpid(), what, made++);
  std::error_code ec;
  fs::remove_all(path_, ec);
  if (!fs::create_directories(path_, ec) || ec)
    throw InputError(fmt::format("scratch folder '{}' cannot be created: {}", path_.string(),
                                 ec ? ec.message() : "unknown error"));
}

ScratchDir::~ScratchDir() {
  std::error_code ec;
  fs::remove_all(path_, ec);
}

}  // namespace lsm
