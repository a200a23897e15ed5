#pragma once
// `lsm plot`: hands a run folder to the plotting package python/lsm_plot under Debian's python3.
#include <string>
#include <vector>

namespace lsm {

// Replaces this process by `python3 -m lsm_plot DIR ARGS...` (its exit code becomes lsm's);
// returns only by throwing InputError when the package or the interpreter cannot be found.
[[noreturn]] void exec_plot(const std::string& dir, const std::vector<std::string>& args);

}  // namespace lsm
