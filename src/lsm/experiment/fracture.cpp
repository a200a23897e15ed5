// The fracture experiment (EXPERIMENTS.md): a block between two plates glued to its end rows, the
// top plate driven at a constant engineering strain rate (compression for strain_rate > 0, tension
// for < 0), the bottom one held. series.csv: strain_axial, stress_axial (compression positive),
// broken_bonds, dt (the step in use); plates.csv: the plates' positions, velocities and the forces the block puts on
// them; summary: the peak of the stress in the loading direction and the bonds broken before and
// after it.
#include <algorithm>
#include <cmath>
#include <tuple>
#include <unordered_map>
#include <fmt/format.h>
#include <fstream>
#include <numbers>
#include <sstream>

#include "lsm/core/error.hpp"
#include "lsm/experiment/analysis.hpp"
#include "lsm/experiment/experiment.hpp"
#include "lsm/experiment/series.hpp"

namespace lsm {
namespace {

constexpr const char* bottom_name = "bottom";
constexpr const char* top_name = "top";

struct PlateState {
  double x = 0, y = 0, fx = 0, fy = 0;  // mean centre, total force of the rest of the model on it
};

PlateState plate_state(const ParticleStore& p, const Plate& g) {
  PlateState s;
  for (Index i : g.members) {
    s.x += p.x[i];
    s.y += p.y[i];
    s.fx += p.fx[i];
    s.fy += p.fy[i];
  }
  const auto n = static_cast<double>(g.members.size());
  s.x /= n;
  s.y /= n;
  return s;
}

const Plate& group_named(const Model& m, const std::string& name) {
  for (const Plate& g : m.plates)
    if (g.name == name) return g;
  throw InputError(fmt::format("fracture: the plate '{}' is missing from the model", name));
}

// Keeps the rows of a CSV written by this experiment up to `step` (the first cell), dropping
// those a run killed after its checkpoint wrote; returns the kept data rows, split into cells.
std::vector<std::vector<std::string>> trim_after(const std::filesystem::path& path, std::int64_t step) {
  std::ifstream in(path);
  std::string header, line, kept;
  std::vector<std::vector<std::string>> rows;
  if (!std::getline(in, header)) return rows;
  kept = header + "\n";
  while (std::getline(in, line)) {
    std::vector<std::string> cells;
    std::stringstream cells_in(line);
    for (std::string cell; std::getline(cells_in, cell, ',');) cells.push_back(cell);
    if (cells.empty() || std::stoll(cells[0]) > step) break;
    kept += line + "\n";
    rows.push_back(std::move(cells));
  }
  in.close();
  std::ofstream(path, std::ios::trunc) << kept;
  return rows;
}

class Fracture final : public Experiment {
 public:
  Fracture(const Config& c, std::filesystem::path out_dir, bool resumed)
      : c_(c), f_(c.fracture), out_dir_(std::move(out_dir)), resumed_(resumed) {
    if (f_.confining_pressure > 0 && c.boundary_x != Boundary::free)
      throw InputError("fracture.confining_pressure: needs free sides (boundary.x \"free\")");
  }

  // The plates are the particles of the lowest and highest plate_rows rows, driven as rigid groups.
  void prepare(Model& m) override {
    ParticleStore& p = m.particles;
    double ymin = INFINITY, ymax = -INFINITY;
    for (std::size_t k = 0; k < p.n_owned; ++k) {
      ymin = std::min(ymin, p.y[k]);
      ymax = std::max(ymax, p.y[k]);
    }
    const double spacing = m.typical_spacing;
    const double band = (f_.plate_rows - 0.5) * spacing * std::numbers::sqrt3 / 2.0;
    if (ymax - ymin < 2 * band + spacing)
      throw InputError(fmt::format("fracture.plate_rows: {} rows at each end leave no block between "
                                   "the plates (height {:.3g} r0)", f_.plate_rows, ymax - ymin));
    Plate bottom, top;
    bottom.name = bottom_name;
    top.name = top_name;
    bottom.drive.ramp_time = top.drive.ramp_time = f_.ramp_time;
    for (std::size_t k = 0; k < p.n_owned; ++k) {
      const bool low = p.y[k] <= ymin + band, high = p.y[k] >= ymax - band;
      if (!low && !high) continue;
      if (p.motion_group[k] != free_motion)
        throw InputError(fmt::format("fracture: particle {} of an end row is already in plate "
                                     "'{}'", p.gid[k], m.plates[p.motion_group[k]].name));
      (low ? bottom : top).members.push_back(static_cast<Index>(k));
      (low ? bottom : top).member_mass += p.mass[k];
    }
    // Engineering strain of the block between the plates: the distance between their inner rows.
    double top_inner = INFINITY, bottom_inner = -INFINITY;
    for (Index i : top.members) top_inner = std::min(top_inner, p.y[i]);
    for (Index i : bottom.members) bottom_inner = std::max(bottom_inner, p.y[i]);
    top.drive.velocity = {0, -f_.strain_rate * (top_inner - bottom_inner)};
    for (Plate* g : {&bottom, &top}) {
      const auto index = static_cast<std::int16_t>(m.plates.size());
      for (Index i : g->members) {
        p.motion_group[i] = index;
        p.tags[i] |= 1u << (index % 32);
        p.damping[i] = 0;  // imposed motion: no viscous drag to book
      }
      m.plates.push_back(std::move(*g));
    }
    if (f_.confining_pressure > 0) add_confinement(m, ymin, ymax);
  }

  // Frictionless walls on both free sides, each pushed in by the confining pressure over the
  // block's height as a damped body of one particle mass per r0 of wall.
  void add_confinement(Model& m, double ymin, double ymax) {
    const ParticleStore& p = m.particles;
    double left = INFINITY, right = -INFINITY;
    for (std::size_t k = 0; k < p.n_owned; ++k) {
      left = std::min(left, p.x[k] - p.radius[k]);
      right = std::max(right, p.x[k] + p.radius[k]);
    }
    const double length = ymax - ymin + m.typical_spacing;
    const NormalLoad load{.on = true, .pressure = f_.confining_pressure, .length = length, .mass = length,
                          .damping = 2.0 * length, .speed = 0.0};
    for (const auto& [name, x, nx] : {std::tuple{"left", left, 1.0}, std::tuple{"right", right, -1.0}}) {
      Wall w;
      w.name = name;
      w.point = {x, 0.0};
      w.normal = {nx, 0.0};
      w.k = m.contact_k;
      w.load = load;
      m.walls.push_back(w);
    }
  }

  void start(const Simulation& sim) override {
    const Model& m = sim.model();
    const Plate& bottom = group_named(m, bottom_name);
    const Plate& top = group_named(m, top_name);
    // Initial length and width from the present positions (a resumed run takes the length back
    // from its checkpoint: from moved positions less the travel it differed in the last bits).
    const ParticleStore& p = m.particles;
    const double travel = top.drive.ramped(sim.time());
    double top_inner = INFINITY, bottom_inner = -INFINITY, xmin = INFINITY, xmax = -INFINITY;
    for (Index i : top.members) {
      top_inner = std::min(top_inner, p.y[i] - top.drive.velocity[1] * travel);
      xmin = std::min(xmin, p.x[i]);
      xmax = std::max(xmax, p.x[i]);
    }
    for (Index i : bottom.members) bottom_inner = std::max(bottom_inner, p.y[i]);
    length0_ = top_inner - bottom_inner;
    // A lattice of nx particles per row is nx r0 wide (its area per particle is sqrt(3)/2 r0^2).
    // A lattice cut to a region (any angle) and a packing fill it, so their width is the region's.
    width_ = c_.lattice && c_.lattice->region ? (*c_.lattice->region)[2] - (*c_.lattice->region)[0]
             : c_.packing                     ? c_.packing->region[2] - c_.packing->region[0]
             : c_.lattice                     ? c_.lattice->nx * c_.lattice->spacing
                                              : xmax - xmin + m.typical_spacing;
    sense_ = f_.strain_rate > 0 ? 1.0 : -1.0;

    const std::vector<std::string> series_columns{"step", "time", "strain_axial", "stress_axial", "broken_bonds", "dt"};
    if (resumed_) {
      for (const auto& row : trim_after(out_dir_ / "series.csv", sim.step_count()))
        consider(std::stod(row[2]), std::stod(row[3]), std::stoll(row[4]));
    }
    series_ = std::make_unique<SeriesCsv>(out_dir_ / "series.csv", series_columns, resumed_);
  }

  void sample(const Simulation& sim) override {
    const Model& m = sim.model();
    const double t = sim.time();
    if (sim.step_count() == last_sampled_) return;  // the last step may also be an interval step
    last_sampled_ = sim.step_count();
    const Plate& bottom = group_named(m, bottom_name);
    const Plate& top = group_named(m, top_name);
    const PlateState b = plate_state(m.particles, bottom), u = plate_state(m.particles, top);
    // Shortening over the initial length (compression positive); the bottom plate is held.
    const double strain = -top.displacement[1] / length0_;
    // The block pushes the top plate up and the bottom one down in compression: the mean of the
    // two ends over the width (their difference is the block's inertia and drag).
    const double stress = 0.5 * (u.fy - b.fy) / width_;
    const std::int64_t broken = sim.broken_bonds();
    series_->row({static_cast<double>(sim.step_count()), t, strain, stress, static_cast<double>(broken), sim.dt()});
    consider(strain, stress, broken);
  }

  std::vector<double> state() const override { return {length0_}; }
  void restore(const std::vector<double>& state) override {
    if (state.size() != 1) throw InputError("the checkpoint holds no fracture experiment's initial length");
    length0_ = state[0];
  }

  // (the plates' members alone: their positions and forces)
  std::optional<std::vector<GlobalId>> sampled_particles() const override { return std::vector<GlobalId>{}; }

  void flush() override {
    if (series_) series_->flush();
  }
  std::vector<std::string> files() const override { return {"series.csv"}; }

  void finish(const Simulation& sim, toml::table& summary) override {
    series_->flush();
    summary.insert("peak_stress", peak_stress_);
    summary.insert("strain_at_peak", strain_at_peak_);
    summary.insert("broken_bonds_before_peak", broken_at_peak_);
    summary.insert("broken_bonds_after_peak", sim.broken_bonds() - broken_at_peak_);
    summary.insert("stress_final", stress_last_);
    summary.insert("strain_final", strain_last_);
    summary.insert("block_length", length0_);
    summary.insert("block_width", width_);
    put_crack_pattern(sim.model(), summary);
    // The figures the run came for, printed as the waves' and elastic experiments' are.
    fmt::print("lsm: fracture: peak stress {:.5g} at strain {:.4g}; {} bonds broken ({} before the peak), "
               "stress at the end {:.4g}\n",
               peak_stress_, strain_at_peak_, sim.broken_bonds(), broken_at_peak_, stress_last_);
  }

 private:
  // The crack pattern from the broken pairs at their present positions; the band is a fifth of
  // the block's width thick (a measure in the block's size, so models of any particle size compare).
  void put_crack_pattern(const Model& m, toml::table& summary) const {
    const ParticleStore& p = m.particles;
    std::unordered_map<GlobalId, std::size_t> index;
    for (std::size_t k = 0; k < p.size(); ++k) index.emplace(p.gid[k], k);
    std::vector<double> x, y, dx, dy;
    for (const auto& entry : m.broken.entries()) {
      const auto a = index.find(static_cast<GlobalId>(entry.first >> 32));
      const auto b = index.find(static_cast<GlobalId>(entry.first & 0xffffffffu));
      if (a == index.end() || b == index.end()) continue;
      double ex = p.x[b->second] - p.x[a->second], ey = p.y[b->second] - p.y[a->second];
      ex += m.box.nearest_image(0, ex) * m.box.length[0];
      ey += m.box.nearest_image(1, ey) * m.box.length[1];
      x.push_back(p.x[a->second] + 0.5 * ex), y.push_back(p.y[a->second] + 0.5 * ey);
      dx.push_back(ex), dy.push_back(ey);
    }
    const CrackPattern c = crack_pattern(x, y, dx, dy, 0.2 * width_);
    auto put = [&](const char* key, double v) { summary.insert(key, std::isfinite(v) ? v : NAN); };
    put("crack_bond_angle_mean", c.bond_angle_mean);
    put("crack_band_angle", c.band_angle);
    put("crack_band_fraction", c.band_fraction);
    summary.insert("crack_band_width", 0.2 * width_);
  }

  void consider(double strain, double stress, std::int64_t broken) {
    if (!has_peak_ || sense_ * stress > sense_ * peak_stress_) {
      has_peak_ = true;
      peak_stress_ = stress;
      strain_at_peak_ = strain;
      broken_at_peak_ = broken;
    }
    stress_last_ = stress;
    strain_last_ = strain;
  }

  Config c_;
  FractureConfig f_;
  std::filesystem::path out_dir_;
  bool resumed_;
  double length0_ = 1, width_ = 1, sense_ = 1;
  std::unique_ptr<SeriesCsv> series_;
  std::int64_t last_sampled_ = -1;
  bool has_peak_ = false;
  double peak_stress_ = 0, strain_at_peak_ = 0, stress_last_ = 0, strain_last_ = 0;
  std::int64_t broken_at_peak_ = 0;
};

}  // namespace

std::unique_ptr<Experiment> make_fracture(const Config& c, const std::filesystem::path& out_dir,
                                          bool resumed) {
  return std::make_unique<Fracture>(c, out_dir, resumed);
}

}  // namespace lsm
