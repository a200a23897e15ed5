#include "lsm/output/vtk.hpp"

#include <bit>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fmt/format.h>
#include <fstream>
#include <functional>
#include <optional>
#include <string_view>
#include <system_error>
#include <type_traits>

#include "lsm/core/error.hpp"
#include "lsm/output/files.hpp"
#include "lsm/physics/interactions.hpp"

namespace lsm {
namespace fs = std::filesystem;

double particle_stress_area(double radius) { return 2.0 * std::sqrt(3.0) * radius * radius; }

ParticleStress particle_stress(const Simulation& sim) {
  const Model& m = sim.model();
  const ParticleStore& p = m.particles;
  const BondList& b = m.bonds;
  const PairList& pl = sim.neighbours().pairs();
  const double lx = m.box.length[0], ly = m.box.length[1];
  const std::size_t n = p.size();
  ParticleStress s;
  s.xx.assign(n, 0.0);
  s.yy.assign(n, 0.0);
  s.xy.assign(n, 0.0);
  // Half of the pair's s d (x) d to each end: d (x) d is the same seen from either end.
  auto add = [&](Index i, Index j, double f, double dx, double dy) {
    const double hxx = 0.5 * f * dx * dx, hyy = 0.5 * f * dy * dy, hxy = 0.5 * f * dx * dy;
    s.xx[i] += hxx; s.yy[i] += hyy; s.xy[i] += hxy;
    s.xx[j] += hxx; s.yy[j] += hyy; s.xy[j] += hxy;
  };
  for (std::size_t q = 0; q < b.size(); ++q) {
    if (!b.alive(q)) continue;
    const double dx = p.x[b.j[q]] - p.x[b.i[q]] + b.image_x[q] * lx;
    const double dy = p.y[b.j[q]] - p.y[b.i[q]] + b.image_y[q] * ly;
    add(b.i[q], b.j[q], bond_force_factor(b.k(q), b.r0[q], std::sqrt(dx * dx + dy * dy)), dx, dy);
  }
  for (std::size_t q = 0; q < pl.size(); ++q) {
    const double dx = p.x[pl.j[q]] - p.x[pl.i[q]] + pl.image_x[q] * lx;
    const double dy = p.y[pl.j[q]] - p.y[pl.i[q]] + pl.image_y[q] * ly;
    const double f = repulsion_force_factor(m.contact_k, pl.r0[q], std::sqrt(dx * dx + dy * dy));
    if (f != 0.0) add(pl.i[q], pl.j[q], f, dx, dy);
  }
  for (std::size_t k = 0; k < n; ++k) {
    const double inv_area = 1.0 / particle_stress_area(p.radius[k]);
    s.xx[k] *= inv_area; s.yy[k] *= inv_area; s.xy[k] *= inv_area;
  }
  return s;
}

namespace {

constexpr const char* byte_order =
    std::endian::native == std::endian::little ? "LittleEndian" : "BigEndian";

// One array of the appended block: its XML header line and a function that writes its values.
struct Block {
  std::string type, name;
  int components = 1;
  std::size_t values = 0;      // number of scalars (tuples * components)
  std::size_t value_size = 8;  // bytes per scalar
  std::vector<std::string> component_names = {};
  bool field = false;          // FieldData: also NumberOfTuples
  std::function<void(std::FILE*)> emit = {};
  std::uint64_t offset = 0;

  std::uint64_t bytes() const { return static_cast<std::uint64_t>(values * value_size); }
  std::string header(int indent) const {
    std::string h = fmt::format("{:{}}<DataArray type=\"{}\" Name=\"{}\"", "", indent, type, name);
    if (components != 1) h += fmt::format(" NumberOfComponents=\"{}\"", components);
    for (std::size_t c = 0; c < component_names.size(); ++c)
      h += fmt::format(" ComponentName{}=\"{}\"", c, component_names[c]);
    if (field) h += fmt::format(" NumberOfTuples=\"{}\"", values / components);
    return h + fmt::format(" format=\"appended\" offset=\"{}\"/>\n", offset);
  }
};

class File {
 public:
  explicit File(const fs::path& p) : path_(p), f_(std::fopen(p.c_str(), "wb")) {
    if (!f_) throw InputError(fmt::format("cannot write '{}': {}", p.string(), std::strerror(errno)));
  }
  ~File() {
    if (f_) std::fclose(f_);
  }
  File(const File&) = delete;
  File& operator=(const File&) = delete;
  std::FILE* get() const { return f_; }
  void close() {
    const bool bad = std::ferror(f_) != 0;
    const int rc = std::fclose(f_);
    f_ = nullptr;
    if (bad || rc != 0) throw InputError(fmt::format("cannot write '{}'", path_.string()));
  }

 private:
  fs::path path_;
  std::FILE* f_;
};

template <typename T>
void put(std::FILE* f, const std::vector<T>& v) {
  if (!v.empty()) std::fwrite(v.data(), sizeof(T), v.size(), f);
}

// VTK's name of the type T, so that a store array's type and the file's label cannot part.
template <typename T>
constexpr const char* vtk_type() {
  if constexpr (std::is_same_v<T, double>) return "Float64";
  else if constexpr (std::is_same_v<T, std::int32_t>) return "Int32";
  else if constexpr (std::is_same_v<T, std::uint32_t>) return "UInt32";
  else if constexpr (std::is_same_v<T, std::int64_t>) return "Int64";
  else static_assert(sizeof(T) == 0, "no VTK type for this array");
}

// A PointData array of one value per owned particle, straight from the store.
template <typename T>
Block per_particle(std::string name, const std::vector<T>& src, std::size_t n) {
  Block b{.type = vtk_type<T>(), .name = std::move(name), .values = n, .value_size = sizeof(T)};
  b.emit = [&src, n](std::FILE* f) {
    if (n > 0) std::fwrite(src.data(), sizeof(T), n, f);
  };
  return b;
}

// Two per-particle arrays (and z = 0) as one array of three components.
Block xyz(std::string name, const std::vector<double>& a, const std::vector<double>& b,
          std::size_t n) {
  Block out{.type = "Float64", .name = std::move(name), .components = 3, .values = 3 * n};
  out.emit = [&a, &b, n](std::FILE* f) {
    std::vector<double> v(3 * n);
    for (std::size_t k = 0; k < n; ++k) {
      v[3 * k] = a[k];
      v[3 * k + 1] = b[k];
      v[3 * k + 2] = 0.0;
    }
    put(f, v);
  };
  return out;
}

}  // namespace

std::size_t write_vtu(const fs::path& path, const Simulation& sim) {
  const Model& m = sim.model();
  const ParticleStore& p = m.particles;
  const BondList& bonds = m.bonds;
  const std::size_t n = p.n_owned;

  // Bonds drawn: both ends owned and no periodic image between them.
  std::vector<std::size_t> drawn;
  drawn.reserve(bonds.size());
  std::int64_t periodic_skipped = 0;
  for (std::size_t q = 0; q < bonds.size(); ++q) {
    if (!bonds.alive(q)) continue;
    if (static_cast<std::size_t>(bonds.i[q]) >= n || static_cast<std::size_t>(bonds.j[q]) >= n)
      continue;
    if (bonds.image_x[q] != 0 || bonds.image_y[q] != 0) {
      ++periodic_skipped;
      continue;
    }
    drawn.push_back(q);
  }
  const std::size_t nb = drawn.size(), cells = n + nb;
  const ParticleStress stress = particle_stress(sim);
  const double time = sim.time();
  const std::int64_t step = sim.step_count();

  std::vector<Block> field, point, points, cell;
  field.push_back({.type = "Float64", .name = "TimeValue", .values = 1, .field = true,
                   .emit = [time](std::FILE* f) { std::fwrite(&time, sizeof time, 1, f); }});
  field.push_back({.type = "Int64", .name = "step", .values = 1, .field = true,
                   .emit = [step](std::FILE* f) { std::fwrite(&step, sizeof step, 1, f); }});
  field.push_back({.type = "Int64", .name = "periodic_bonds_not_drawn", .values = 1, .field = true,
                   .emit = [periodic_skipped](std::FILE* f) {
                     std::fwrite(&periodic_skipped, sizeof periodic_skipped, 1, f);
                   }});

  point.push_back(xyz("velocity", p.vx, p.vy, n));
  point.push_back(per_particle("radius", p.radius, n));
  point.push_back(per_particle("grain", p.grain, n));
  point.push_back(per_particle("tags", p.tags, n));
  point.push_back(per_particle("broken_bonds", p.broken_bonds, n));
  {
    Block b{.type = "Float64", .name = "stress", .components = 3, .values = 3 * n,
            .component_names = {"xx", "yy", "xy"}};
    b.emit = [&stress, n](std::FILE* f) {
      std::vector<double> v(3 * n);
      for (std::size_t k = 0; k < n; ++k) {
        v[3 * k] = stress.xx[k];
        v[3 * k + 1] = stress.yy[k];
        v[3 * k + 2] = stress.xy[k];
      }
      put(f, v);
    };
    point.push_back(std::move(b));
  }
  point.push_back(per_particle("heat", p.heat, n));
  point.push_back(per_particle("id", p.gid, n));

  points.push_back(xyz("Points", p.x, p.y, n));

  cell.push_back({.type = "Int64", .name = "connectivity", .values = n + 2 * nb,
                  .emit = [&](std::FILE* f) {
                    std::vector<std::int64_t> v;
                    v.reserve(n + 2 * nb);
                    for (std::size_t k = 0; k < n; ++k) v.push_back(static_cast<std::int64_t>(k));
                    for (std::size_t q : drawn) {
                      v.push_back(bonds.i[q]);
                      v.push_back(bonds.j[q]);
                    }
                    put(f, v);
                  }});
  cell.push_back({.type = "Int64", .name = "offsets", .values = cells,
                  .emit = [&](std::FILE* f) {
                    std::vector<std::int64_t> v(cells);
                    for (std::size_t k = 0; k < n; ++k) v[k] = static_cast<std::int64_t>(k + 1);
                    for (std::size_t c = 0; c < nb; ++c)
                      v[n + c] = static_cast<std::int64_t>(n + 2 * (c + 1));
                    put(f, v);
                  }});
  cell.push_back({.type = "UInt8", .name = "types", .values = cells, .value_size = 1,
                  .emit = [&](std::FILE* f) {
                    std::vector<std::uint8_t> v(cells, 3);  // VTK_LINE
                    std::fill(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(n), 1);  // VTK_VERTEX
                    put(f, v);
                  }});

  std::uint64_t offset = 0;
  for (auto* group : {&field, &point, &points, &cell})
    for (Block& b : *group) {
      b.offset = offset;
      offset += sizeof(std::uint64_t) + b.bytes();
    }

  std::string xml = "<?xml version=\"1.0\"?>\n";
  xml += fmt::format(
      "<!-- lsm particle snapshot, step {}, time {:.17g} (model units). One vertex per particle, "
      "one line per intact bond; {} bonds across a periodic boundary are not drawn. stress: "
      "per-particle virial stress [xx, yy, xy] of bond and repulsion forces, tension positive, "
      "sigma_i = (1/A_i) sum_j 1/2 f_ij (x) r_ij over A_i = 2 sqrt(3) R_i^2 (the particle's "
      "Voronoi cell in a triangular packing, sqrt(3)/2 r0^2 in the lattice); no friction, wall "
      "or kinetic part. heat: frictional heat made at the particle's contacts. -->\n",
      step, time, periodic_skipped);
  xml += fmt::format("<VTKFile type=\"UnstructuredGrid\" version=\"1.0\" byte_order=\"{}\" "
                     "header_type=\"UInt64\">\n",
                     byte_order);
  xml += "  <UnstructuredGrid>\n    <FieldData>\n";
  for (const Block& b : field) xml += b.header(6);
  xml += "    </FieldData>\n";
  xml += fmt::format("    <Piece NumberOfPoints=\"{}\" NumberOfCells=\"{}\">\n", n, cells);
  xml += "      <PointData Scalars=\"radius\" Vectors=\"velocity\">\n";
  for (const Block& b : point) xml += b.header(8);
  xml += "      </PointData>\n      <Points>\n";
  for (const Block& b : points) xml += b.header(8);
  xml += "      </Points>\n      <Cells>\n";
  for (const Block& b : cell) xml += b.header(8);
  xml += "      </Cells>\n    </Piece>\n  </UnstructuredGrid>\n";
  xml += "  <AppendedData encoding=\"raw\">\n   _";

  const fs::path tmp = path.string() + ".tmp";
  {
    File out(tmp);
    std::FILE* f = out.get();
    std::fwrite(xml.data(), 1, xml.size(), f);
    for (auto* group : {&field, &point, &points, &cell})
      for (const Block& b : *group) {
        const std::uint64_t bytes = b.bytes();
        std::fwrite(&bytes, sizeof bytes, 1, f);
        b.emit(f);
      }
    const std::string tail = "\n  </AppendedData>\n</VTKFile>\n";
    std::fwrite(tail.data(), 1, tail.size(), f);
    out.close();
  }
  fs::rename(tmp, path);
  return nb;
}

std::string pvd_text(const std::vector<SnapshotSeries::Entry>& entries) {
  std::string s = "<?xml version=\"1.0\"?>\n";
  s += fmt::format("<VTKFile type=\"Collection\" version=\"1.0\" byte_order=\"{}\">\n", byte_order);
  s += "  <Collection>\n";
  for (const auto& e : entries)
    s += fmt::format("    <DataSet timestep=\"{:.17g}\" group=\"\" part=\"0\" file=\"{}\"/>\n",
                     e.time, e.file);
  s += "  </Collection>\n</VTKFile>\n";
  return s;
}

namespace {

// The step of a snapshot file name "particles_<step>.vtu", or -1 for any other name.
std::int64_t snapshot_step(const std::string& name) {
  constexpr std::string_view head = "particles_", tail = ".vtu";
  if (name.size() <= head.size() + tail.size() || !name.starts_with(head) || !name.ends_with(tail))
    return -1;
  const std::string digits = name.substr(head.size(), name.size() - head.size() - tail.size());
  if (digits.size() > 18 || digits.find_first_not_of("0123456789") != std::string::npos) return -1;
  return std::stoll(digits);
}

// The value of attribute `key` in one line of a .pvd written by pvd_text.
std::optional<std::string> attribute(const std::string& line, const std::string& key) {
  const std::string open = " " + key + "=\"";
  const auto at = line.find(open);
  if (at == std::string::npos) return std::nullopt;
  const auto from = at + open.size(), to = line.find('"', from);
  if (to == std::string::npos) return std::nullopt;
  return line.substr(from, to - from);
}

}  // namespace

SnapshotSeries::SnapshotSeries(fs::path out_dir, std::int64_t first_step)
    : out_dir_(std::move(out_dir)) {
  const fs::path dir = out_dir_ / "snapshots";
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec)
    throw InputError(fmt::format("snapshot folder '{}' cannot be created: {}", dir.string(),
                                 ec.message()));
  if (first_step > 0) {
    std::ifstream in(pvd_path());
    std::string line;
    while (std::getline(in, line)) {
      const auto time = attribute(line, "timestep"), file = attribute(line, "file");
      if (!time || !file || !file->starts_with("snapshots/")) continue;
      const std::int64_t step = snapshot_step(file->substr(std::string_view("snapshots/").size()));
      // (a snapshot at the checkpoint's own step was written before it: kept)
      if (step >= 0 && step <= first_step) entries_.push_back({step, std::strtod(time->c_str(), nullptr), *file});
    }
  }
  for (const auto& e : fs::directory_iterator(dir, ec)) {
    const std::int64_t step = snapshot_step(e.path().filename().string());
    if (step > first_step || (first_step == 0 && step >= 0)) fs::remove(e.path(), ec);
  }
}

void SnapshotSeries::write(const Simulation& sim) {
  const std::string file = fmt::format("snapshots/particles_{:09d}.vtu", sim.step_count());
  write_vtu(out_dir_ / file, sim);
  entries_.push_back({sim.step_count(), sim.time(), file});
  write_file_atomic(pvd_path(), pvd_text(entries_));
}

}  // namespace lsm
