#include "lsm/output/files.hpp"

#include <algorithm>
#include <initializer_list>

#include <cerrno>
#include <cstring>
#include <fmt/format.h>
#include <fstream>

#include "lsm/core/error.hpp"

namespace lsm {
namespace fs = std::filesystem;

namespace {
// Only a folder whose files all end in one of `ext` (snapshots, figures), or that holds a run's
// energy.csv or summary.json (a side run's, dem-compare's), is taken for lsm's own.
bool lsm_folder(const fs::path& d, std::initializer_list<const char*> ext) {
  std::error_code ec;
  if (!fs::is_directory(d, ec)) return false;
  if (ext.size() == 0) return fs::exists(d / "energy.csv", ec) || fs::exists(d / "summary.json", ec);
  for (const fs::directory_entry& e : fs::directory_iterator(d, ec)) {
    const std::string x = e.path().extension().string();
    if (!e.is_regular_file(ec) || std::none_of(ext.begin(), ext.end(), [&](const char* a) { return x == a; })) return false;
  }
  return true;
}

// --overwrite: the files and folders an earlier run wrote there go first, so that none of them
// sits beside the new run's as if it were its own (the folder's other files are left alone).
constexpr const char* output_files[] = {"summary.json", "summary.json.tmp", "energy.csv", "contacts.csv",
                                        "plates.csv", "grains.csv", "series.csv", "events.csv", "profile.csv",
                                        "profiles.csv", "seismograms.csv", "particles.pvd", "checkpoint.lsmc",
                                        "checkpoint.lsmc.tmp"};

void remove_earlier_outputs(const fs::path& dir) {
  std::error_code ec;
  for (const char* f : output_files)
    if (fs::is_regular_file(dir / f, ec)) fs::remove(dir / f, ec);
  if (lsm_folder(dir / "snapshots", {".vtu", ".tmp"})) fs::remove_all(dir / "snapshots", ec);
  if (lsm_folder(dir / "figures", {".png", ".svg", ".pdf", ".tmp"})) fs::remove_all(dir / "figures", ec);
  for (const char* side : {"bare_fault", "lsm", "dem"})
    if (lsm_folder(dir / side, {})) fs::remove_all(dir / side, ec);
}
}  // namespace

void prepare_output_dir(const fs::path& dir, bool overwrite) {
  std::error_code ec;
  if (fs::exists(dir, ec)) {
    if (!fs::is_directory(dir, ec))
      throw InputError(fmt::format("output folder '{}' is a file, not a folder", dir.string()));
    if (!fs::is_empty(dir, ec) && !overwrite)
      throw InputError(fmt::format("output folder '{}' is not empty (use --overwrite to replace "
                                   "its files)", dir.string()));
    if (overwrite) remove_earlier_outputs(dir);
    for (const char* f : output_files)  // (found only when the run writes it: a rename's raw error)
      if (fs::exists(dir / f, ec) && !fs::is_regular_file(dir / f, ec))
        throw InputError(fmt::format("output folder '{}' holds a folder '{}' where lsm writes a file", dir.string(), f));
  } else if (!fs::create_directories(dir, ec) || ec) {
    throw InputError(fmt::format("output folder '{}' cannot be created: {}", dir.string(),
                                 ec ? ec.message() : "unknown error"));
  }
  fs::remove(dir / "summary.json", ec);
  const fs::path probe = dir / ".lsm-write-test";
  std::FILE* f = std::fopen(probe.c_str(), "w");
  if (!f)
    throw InputError(fmt::format("output folder '{}' cannot be written: {}", dir.string(),
                                 std::strerror(errno)));
  std::fclose(f);
  fs::remove(probe, ec);
}

void write_file_atomic(const fs::path& path, const std::string& text) {
  const fs::path tmp = path.string() + ".tmp";
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    out << text;
    out.flush();
    if (!out) throw InputError(fmt::format("cannot write '{}'", tmp.string()));
  }
  fs::rename(tmp, path);
}

EnergyCsv::EnergyCsv(const fs::path& path, bool append, double time_scale, double energy_scale)
    : time_scale_(time_scale), energy_scale_(energy_scale) {
  f_ = std::fopen(path.c_str(), append ? "a" : "w");
  if (!f_) throw InputError(fmt::format("cannot write '{}': {}", path.string(), std::strerror(errno)));
  if (!append)
    std::fputs("step,time,dt,kinetic,elastic,viscous,fracture,heat,work,balance_error,"
               "balance_error_raw,correction,kinetic_rotational\n", f_);
}

EnergyCsv::~EnergyCsv() {
  if (f_) std::fclose(f_);
}

void EnergyCsv::write(const EnergySample& s, const EnergyBalance::Errors& e) {
  const auto& a = s.accounts;
  const double t = time_scale_, u = energy_scale_;
  fmt::print(f_, "{},{:.17g},{:.17g},{:.17g},{:.17g},{:.17g},{:.17g},{:.17g},{:.17g},{:.6e},{:.6e},{:.17g},{:.17g}\n",
             s.step, t * s.time, t * s.dt, u * s.kinetic, u * s.elastic, u * a.viscous,
             u * a.fracture, u * a.heat, u * a.work, e.corrected, e.raw, u * s.correction,
             u * s.kinetic_rotational);
}

void EnergyCsv::flush() { std::fflush(f_); }

}  // namespace lsm

namespace lsm {

ContactsCsv::ContactsCsv(const fs::path& path, bool append) {
  f_ = std::fopen(path.c_str(), append ? "a" : "w");
  if (!f_) throw InputError(fmt::format("cannot write '{}': {}", path.string(), std::strerror(errno)));
  if (!append)
    std::fputs("step,time,contacts,stick,slip,start,stop,bounce,sweeps_mean,unconverged\n", f_);
}

ContactsCsv::~ContactsCsv() {
  if (f_) std::fclose(f_);
}

void ContactsCsv::write(std::int64_t step, double time, std::size_t contacts,
                        const std::int64_t* counts, double sweeps_mean, std::int64_t unconverged) {
  fmt::print(f_, "{},{:.17g},{},{},{},{},{},{},{:.4g},{}\n", step, time, contacts, counts[0],
             counts[1], counts[2], counts[3], counts[4], sweeps_mean, unconverged);
}

void ContactsCsv::flush() { std::fflush(f_); }

}  // namespace lsm
