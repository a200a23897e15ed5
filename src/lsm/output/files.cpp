#include "lsm/output/files.hpp"

#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <fmt/format.h>
#include <fstream>
#include <vector>

#include "lsm/core/error.hpp"

namespace lsm {
namespace fs = std::filesystem;

namespace {
// --overwrite: what an earlier run wrote goes first, so that none of it sits beside the new run's
// outputs as if it were theirs: lsm's own file names, the snapshot files and figure images lsm
// writes, the same inside a side run's or dem-compare's run folders; a folder is removed only
// when that leaves it empty (a user's other files and folders stay).
constexpr const char* output_files[] = {"summary.json", "summary.json.tmp", "energy.csv", "contacts.csv",
                                        "plates.csv", "grains.csv", "series.csv", "events.csv", "profile.csv",
                                        "profiles.csv", "seismograms.csv", "particles.pvd", "checkpoint.lsmc",
                                        "checkpoint.lsmc.tmp"};
// The names every run writes (a folder there is refused before anything is removed).
constexpr const char* always_written[] = {"summary.json", "energy.csv", "contacts.csv", "checkpoint.lsmc"};

template <class Match>
void remove_files_in(const fs::path& d, Match&& match) {
  std::error_code ec;
  if (!fs::is_directory(d, ec)) return;
  std::vector<fs::path> gone;
  for (const fs::directory_entry& e : fs::directory_iterator(d, ec))
    if (e.is_regular_file(ec) && match(e.path().filename().string())) gone.push_back(e.path());
  for (const fs::path& f : gone) fs::remove(f, ec);
  fs::remove(d, ec);  // (only if empty)
}

bool is_run_folder(const fs::path& d) {
  std::error_code ec;
  return fs::is_directory(d, ec) && (fs::exists(d / "energy.csv", ec) || fs::exists(d / "summary.json", ec));
}

void remove_earlier_outputs(const fs::path& dir, int depth = 0) {
  std::error_code ec;
  for (const char* f : output_files)
    if (fs::is_regular_file(dir / f, ec)) fs::remove(dir / f, ec);
  remove_files_in(dir / "snapshots", [](const std::string& n) {
    return n.starts_with("particles_") && (n.ends_with(".vtu") || n.ends_with(".vtu.tmp"));
  });
  remove_files_in(dir / "figures", [](const std::string& n) {
    return n.ends_with(".png") || n.ends_with(".gif") || n.ends_with(".mp4") || n.ends_with(".tmp");
  });
  if (depth >= 2) return;
  std::vector<fs::path> sides;
  if (depth == 0) {
    for (const char* side : {"bare_fault", "lsm", "dem"})
      if (fs::is_directory(dir / side, ec)) sides.push_back(dir / side);
  } else {  // (inside dem-compare's lsm/ and dem/: their run folders)
    for (const fs::directory_entry& e : fs::directory_iterator(dir, ec))
      if (is_run_folder(e.path())) sides.push_back(e.path());
  }
  for (const fs::path& side : sides) {
    remove_earlier_outputs(side, depth + 1);
    fs::remove(side, ec);  // (only if empty)
  }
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
    for (const char* f : always_written)  // (else found when the run writes it: a rename's raw error)
      if (fs::exists(dir / f, ec) && !fs::is_regular_file(dir / f, ec))
        throw InputError(fmt::format("output folder '{}' holds a folder '{}' where lsm writes a file", dir.string(), f));
    if (overwrite) remove_earlier_outputs(dir);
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

void write_failed(const fs::path& path, int error) {
  throw InputError(fmt::format("cannot write '{}': {}", path.string(), std::strerror(error)));
}

void put_line(std::FILE* f, const fs::path& path, const std::string& line) {
  if (std::fputs(line.c_str(), f) < 0 || std::fputc('\n', f) == EOF) write_failed(path, errno);
}

FolderLock::FolderLock(const fs::path& dir) {
  fd_ = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (fd_ < 0) return;
  if (::flock(fd_, LOCK_EX | LOCK_NB) == 0) return;
  const int err = errno;
  ::close(fd_);
  fd_ = -1;
  if (err == EWOULDBLOCK)
    throw InputError(fmt::format("output folder '{}' is in use by another lsm run or resume; wait for it to "
                                 "end (or stop it) before writing there", dir.string()));
}

FolderLock::~FolderLock() {
  if (fd_ >= 0) ::close(fd_);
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
    : path_(path), time_scale_(time_scale), energy_scale_(energy_scale) {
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
  put_line(f_, path_,
           fmt::format("{},{:.17g},{:.17g},{:.17g},{:.17g},{:.17g},{:.17g},{:.17g},{:.17g},{:.6e},{:.6e},{:.17g},{:.17g}",
                       s.step, t * s.time, t * s.dt, u * s.kinetic, u * s.elastic, u * a.viscous,
                       u * a.fracture, u * a.heat, u * a.work, e.corrected, e.raw, u * s.correction,
                       u * s.kinetic_rotational));
}

void EnergyCsv::flush() {
  if (std::fflush(f_) != 0) write_failed(path_, errno);
}

}  // namespace lsm

namespace lsm {

ContactsCsv::ContactsCsv(const fs::path& path, bool append) : path_(path) {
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
  put_line(f_, path_, fmt::format("{},{:.17g},{},{},{},{},{},{},{:.4g},{}", step, time, contacts, counts[0],
                                  counts[1], counts[2], counts[3], counts[4], sweeps_mean, unconverged));
}

void ContactsCsv::flush() {
  if (std::fflush(f_) != 0) write_failed(path_, errno);
}

}  // namespace lsm
