#include "lsm/experiment/series_read.hpp"

#include <algorithm>
#include <charconv>
#include <fmt/format.h>
#include <fstream>
#include <string>

#include "lsm/core/error.hpp"

namespace lsm {

std::vector<std::vector<double>> read_series_rows(const std::filesystem::path& path) {
  std::ifstream in(path);
  if (!in) throw InputError(fmt::format("cannot read '{}' to resume the experiment", path.string()));
  std::vector<std::vector<double>> rows;
  std::string line;
  std::getline(in, line);  // header
  for (std::size_t n = 2; std::getline(in, line); ++n) {
    if (line.empty()) continue;
    std::vector<double> row;
    const char* p = line.data();
    const char* end = p + line.size();
    while (p <= end) {
      const char* comma = std::find(p, end, ',');
      double v = 0;
      const auto [q, ec] = std::from_chars(p, comma, v);
      if (ec != std::errc() || q != comma)
        throw InputError(fmt::format("{}:{}: not a number: '{}'", path.string(), n,
                                     std::string(p, comma)));
      row.push_back(v);
      p = comma + 1;
    }
    rows.push_back(std::move(row));
  }
  return rows;
}

}  // namespace lsm
