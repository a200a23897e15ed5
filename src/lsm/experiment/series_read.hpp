#pragma once
// Reading back a numeric series (series.csv, seismograms.csv) when a run resumes, so that an
// experiment's measurements cover the whole run and not only the part after the checkpoint.
#include <filesystem>
#include <vector>

namespace lsm {

// The rows of a CSV file of numbers with one header line; throws InputError if the file is
// missing or a cell is not a number.
std::vector<std::vector<double>> read_series_rows(const std::filesystem::path& path);

}  // namespace lsm
