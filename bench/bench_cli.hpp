#pragma once
// The benchmarks' command line (CLI11): --threads, and parsing that exits 0 after --help and 2
// with CLI11's line on a wrong option.
#include <CLI/CLI.hpp>
#include <cstdlib>

#include "lsm/core/threads.hpp"

namespace lsm::bench {

// Adds --threads N (default: LSM_THREADS, else 1), parses, and sets the thread count.
inline void parse_with_threads(CLI::App& app, int argc, char** argv) {
  int threads = 0;
  app.add_option("--threads", threads, "threads (default LSM_THREADS, else 1)")->check(CLI::Range(1, 4096));
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    std::exit(app.exit(e) == 0 ? 0 : 2);
  }
  if (threads > 0) set_threads(threads);
}

}  // namespace lsm::bench
