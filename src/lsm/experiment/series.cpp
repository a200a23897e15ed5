#include "lsm/experiment/series.hpp"

#include <cerrno>
#include <cstring>
#include <fmt/format.h>

#include "lsm/core/error.hpp"
#include "lsm/output/files.hpp"

namespace lsm {

SeriesCsv::SeriesCsv(const std::filesystem::path& path, const std::vector<std::string>& columns, bool append)
    : columns_(columns.size()), path_(path) {
  f_ = std::fopen(path.c_str(), append ? "a" : "w");
  if (!f_) throw InputError(fmt::format("cannot write '{}': {}", path.string(), std::strerror(errno)));
  if (!append) {
    std::string header;
    for (std::size_t k = 0; k < columns.size(); ++k) header += (k ? "," : "") + columns[k];
    fmt::print(f_, "{}\n", header);
  }
}

SeriesCsv::~SeriesCsv() {
  if (f_) std::fclose(f_);
}

void SeriesCsv::row(const double* v, std::size_t n) {
  if (n != columns_)
    throw std::logic_error(fmt::format("{}: a row of {} values for {} columns", path_.string(), n, columns_));
  std::string line;
  for (std::size_t k = 0; k < n; ++k) line += fmt::format("{}{}", k ? "," : "", v[k]);
  put_line(f_, path_, line);
}

void SeriesCsv::row(const std::string& label_after_first, const std::vector<double>& values) {
  // The label is the third cell (after step and time), as in plates.csv.
  if (values.size() + 1 != columns_ || values.size() < 2)
    throw std::logic_error(fmt::format("{}: a row of {} cells for {} columns", path_.string(),
                                       values.size() + 1, columns_));
  std::string line = fmt::format("{},{},{}", values[0], values[1], label_after_first);
  for (std::size_t k = 2; k < values.size(); ++k) line += fmt::format(",{}", values[k]);
  put_line(f_, path_, line);
}

void SeriesCsv::flush() {
  if (f_ && std::fflush(f_) != 0) write_failed(path_, errno);
}

}  // namespace lsm
