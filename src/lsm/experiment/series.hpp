#pragma once
// A CSV time series with a fixed header (series.csv, seismograms.csv, ...): numbers only, written
// as the shortest text that reads back to the same double, flushed when the writer goes away.
#include <cstdio>
#include <filesystem>
#include <initializer_list>
#include <string>
#include <vector>

namespace lsm {

class SeriesCsv {
 public:
  // append: go on with an existing file (a resumed run) without a new header.
  SeriesCsv(const std::filesystem::path& path, const std::vector<std::string>& columns, bool append = false);
  ~SeriesCsv();
  SeriesCsv(const SeriesCsv&) = delete;
  SeriesCsv& operator=(const SeriesCsv&) = delete;
  void row(std::initializer_list<double> values) { row(values.begin(), values.size()); }
  void row(const std::vector<double>& values) { row(values.data(), values.size()); }
  // A row whose first cell is text (plates.csv: the plate's name), then numbers.
  void row(const std::string& label_after_first, const std::vector<double>& values);
  void flush();
  std::size_t columns() const { return columns_; }

 private:
  void row(const double* v, std::size_t n);
  std::FILE* f_ = nullptr;
  std::size_t columns_ = 0;
  std::filesystem::path path_;
};

}  // namespace lsm
