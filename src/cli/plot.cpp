#include "plot.hpp"

#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fmt/format.h>

#include "lsm/core/error.hpp"

namespace lsm {
namespace fs = std::filesystem;

namespace {

// The folder holding lsm_plot/: the source tree's python/ known at build time, or else python/
// next to the executable (the build copies the package there).
fs::path plot_package_parent() {
  std::error_code ec;
  const fs::path exe_dir = fs::read_symlink("/proc/self/exe", ec).parent_path();
  const fs::path candidates[] = {fs::path(LSM_PLOT_DIR), exe_dir / "python"};
  for (const fs::path& c : candidates)
    if (fs::is_regular_file(c / "lsm_plot" / "__main__.py", ec)) return c;
  throw InputError(fmt::format("the plotting package lsm_plot is not in '{}' nor in '{}'",
                               candidates[0].string(), candidates[1].string()));
}

}  // namespace

void exec_plot(const std::string& dir, const std::vector<std::string>& args) {
  const fs::path parent = plot_package_parent();
  const char* old = std::getenv("PYTHONPATH");
  const std::string path = old && *old ? parent.string() + ":" + old : parent.string();
  setenv("PYTHONPATH", path.c_str(), 1);
  std::vector<std::string> words = {"python3", "-m", "lsm_plot"};
  words.insert(words.end(), args.begin(), args.end());
  words.insert(words.end(), {"--", dir});  // a folder named like an option stays a folder
  std::vector<char*> argv;
  for (std::string& w : words) argv.push_back(w.data());
  argv.push_back(nullptr);
  std::fflush(stdout);
  std::fflush(stderr);
  execv(LSM_PYTHON, argv.data());
  throw InputError(fmt::format("cannot run {}: {}", LSM_PYTHON, std::strerror(errno)));
}

}  // namespace lsm
