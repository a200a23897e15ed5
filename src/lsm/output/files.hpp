#pragma once
// Observers: they read the simulation and write files, never change the model.
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <string>

#include "lsm/energy/energy.hpp"

namespace lsm {

// Makes `dir` ready for a run's files: refuses a non-empty folder unless `overwrite`, checks it
// can be written, and removes a previous run's summary.json so a failed run never looks complete.
void prepare_output_dir(const std::filesystem::path& dir, bool overwrite);

// Holds `dir` for one run or resume (an advisory flock on the folder itself, released however the
// process ends): a second run, resume or --overwrite into a folder a run is writing is refused
// in one line instead of interleaving its files. A folder that cannot be opened is not held (the
// run's own checks name what is wrong with it); a file system without locks holds nothing.
class FolderLock {
 public:
  explicit FolderLock(const std::filesystem::path& dir);
  ~FolderLock();
  FolderLock(const FolderLock&) = delete;
  FolderLock& operator=(const FolderLock&) = delete;

 private:
  int fd_ = -1;
};

// A write or flush of `path` that the file system refused (a full disk): one line naming the file.
[[noreturn]] void write_failed(const std::filesystem::path& path, int error);
// `line` and a newline to f, the CSV file at `path` (write_failed if refused).
void put_line(std::FILE* f, const std::filesystem::path& path, const std::string& line);

// Writes `text` to `path` atomically (temporary file, flush, rename).
void write_file_atomic(const std::filesystem::path& path, const std::string& text);

// energy.csv, one row per sample; the header is fixed by EXPERIMENTS.md / the issue.
class EnergyCsv {
 public:
  // append: go on with an existing file (a resumed run), without a new header.
  // time_scale and energy_scale convert model units to the output's (1 for model units).
  explicit EnergyCsv(const std::filesystem::path& path, bool append = false,
                     double time_scale = 1.0, double energy_scale = 1.0);
  ~EnergyCsv();
  EnergyCsv(const EnergyCsv&) = delete;
  EnergyCsv& operator=(const EnergyCsv&) = delete;
  void write(const EnergySample& s, const EnergyBalance::Errors& e);
  void flush();

 private:
  std::FILE* f_ = nullptr;
  std::filesystem::path path_;
  double time_scale_ = 1.0, energy_scale_ = 1.0;
};

// contacts.csv: per output interval, how many contact-kicks ended in each friction state.
class ContactsCsv {
 public:
  explicit ContactsCsv(const std::filesystem::path& path, bool append = false);
  ~ContactsCsv();
  ContactsCsv(const ContactsCsv&) = delete;
  ContactsCsv& operator=(const ContactsCsv&) = delete;
  // counts: contact-kicks per state since the last row; sweeps per solve since the last row.
  void write(std::int64_t step, double time, std::size_t contacts, const std::int64_t* counts,
             double sweeps_mean, std::int64_t unconverged);
  void flush();

 private:
  std::FILE* f_ = nullptr;
  std::filesystem::path path_;
};

}  // namespace lsm
