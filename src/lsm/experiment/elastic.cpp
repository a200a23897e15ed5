// The elastic experiment (EXPERIMENTS.md): a block between two frictionless plates that close at
// a constant speed, slowly and damped, to a small strain. Stress is the mean plate force over the
// block width; strains come from an affine fit to the displacements of interior particles (a
// gauge away from the plates and the free sides). Young's modulus and Poisson's ratio are the
// slopes of stress and lateral strain against axial strain over the later part of the loading,
// where the response is steady, so constant offsets (seating, viscous lag) drop out.
#include <algorithm>
#include <cmath>
#include <fmt/format.h>
#include <map>
#include <numbers>

#include "lsm/core/error.hpp"
#include "lsm/experiment/analysis.hpp"
#include "lsm/experiment/experiment.hpp"
#include "lsm/experiment/series.hpp"
#include "lsm/experiment/series_read.hpp"
#include "lsm/model/build.hpp"

namespace lsm {
namespace {

class ElasticExperiment : public Experiment {
 public:
  ElasticExperiment(const Config& c, std::filesystem::path out_dir, bool resumed)
      : c_(c), resumed_(resumed), e_(c.elastic), out_dir_(std::move(out_dir)), steps_(c.steps), dt_(c.dt),
        bond_k_(c.bond_k), contact_k_(c.contact_k),
        regular_(c.lattice && c.lattice_bonds && c.particles.empty() && c.bonds.empty()),
        free_(c.boundary_x == Boundary::free && c.boundary_y == Boundary::free) {}

  void prepare(Model& m) override {
    if (!free_)
      throw InputError("elastic: the block needs free boundaries (boundary.x and boundary.y "
                       "\"free\"): its sides must be free to expand");
    if (m.walls.empty()) add_plates(m);
    setup(m);
  }

  void start(const Simulation& sim) override {
    const std::vector<std::string> columns = {"step", "time", "strain_axial", "strain_lateral",
                                              "stress_axial", "dt"};
    if (!resumed_) {
      csv_.emplace(out_dir_ / "series.csv", columns);
      sample(sim);
      return;
    }
    // Resumed: the same plates and gauge, from the scenario's model as built, and the series up
    // to the checkpoint read back; rows the interrupted run wrote after it go.
    Model m = build_model(c_);
    if (m.walls.empty()) add_plates(m);
    setup(m);
    const auto rows = read_series_rows(out_dir_ / "series.csv");
    csv_.emplace(out_dir_ / "series.csv", columns);
    for (const auto& row : rows) {
      if (row.size() != columns.size() || row[0] > static_cast<double>(sim.step_count())) continue;
      csv_->row(row);
      time_.push_back(row[1]);
      axial_.push_back(row[2]);
      lateral_.push_back(row[3]);
      stress_.push_back(row[4]);
    }
  }

 private:
  // The loading axis, the block's width and the gauge's particles, from the model as built.
  void setup(const Model& m) {
    const ParticleStore& p = m.particles;
    const std::size_t n = p.n_owned;
    double rmean = 0;
    for (std::size_t k = 0; k < n; ++k) rmean += p.radius[k];
    rmean /= static_cast<double>(n);
    if (m.walls.size() != 2 ||
        m.walls[0].normal[0] * m.walls[1].normal[0] + m.walls[0].normal[1] * m.walls[1].normal[1] >
            -1.0 + 1e-9)
      throw InputError("elastic: needs no [[wall]] (the plates are made from elastic.strain) or "
                       "exactly two facing walls (opposite normals) as plates");
    axis_ = m.walls[0].normal;
    const std::array<double, 2> side = {-axis_[1], axis_[0]};
    // Coordinates along the loading axis (a) and across it (b).
    std::vector<double> a(n), b(n);
    double amin = INFINITY, amax = -INFINITY, bmin = INFINITY, bmax = -INFINITY;
    for (std::size_t k = 0; k < n; ++k) {
      a[k] = p.x[k] * axis_[0] + p.y[k] * axis_[1];
      b[k] = p.x[k] * side[0] + p.y[k] * side[1];
      amin = std::min(amin, a[k]); amax = std::max(amax, a[k]);
      bmin = std::min(bmin, b[k]); bmax = std::max(bmax, b[k]);
    }
    // Width: the block's extent across the axis, edge radii included, averaged over slices one
    // row (sqrt(3) R) thick, so the staggered rows of a regular lattice give exactly nx r0.
    const double slice = std::numbers::sqrt3 * rmean;
    std::map<long, std::pair<double, double>> extent;
    for (std::size_t k = 0; k < n; ++k) {
      const long s = std::lround((a[k] - amin) / slice);
      auto [it, fresh] = extent.try_emplace(s, b[k] - p.radius[k], b[k] + p.radius[k]);
      if (!fresh) {
        it->second.first = std::min(it->second.first, b[k] - p.radius[k]);
        it->second.second = std::max(it->second.second, b[k] + p.radius[k]);
      }
    }
    width_ = 0;
    for (const auto& [s, e] : extent) width_ += e.second - e.first;
    width_ /= static_cast<double>(extent.size());
    // The gauge: particles at least gauge_margin of the block's size from the plates and sides.
    const double ma = e_.gauge_margin * (amax - amin), mb = e_.gauge_margin * (bmax - bmin);
    for (std::size_t k = 0; k < n; ++k) {
      if (a[k] < amin + ma || a[k] > amax - ma || b[k] < bmin + mb || b[k] > bmax - mb) continue;
      gauge_.push_back(p.gid[k]);
      ref_x_.push_back(p.x[k]);
      ref_y_.push_back(p.y[k]);
    }
    if (gauge_.size() < 3)
      throw InputError(fmt::format("elastic.gauge_margin: {} leaves {} particles in the gauge; "
                                   "make it smaller or the block larger",
                                   e_.gauge_margin, gauge_.size()));
  }

 public:
  void sample(const Simulation& sim) override {
    if (!time_.empty() && sim.time() <= time_.back()) return;  // the last step may come twice
    const ParticleStore& p = sim.model().particles;
    std::vector<double> ux(gauge_.size()), uy(gauge_.size());
    for (std::size_t g = 0; g < gauge_.size(); ++g) {
      const Index i = p.index_of.at(gauge_[g]);
      ux[g] = p.x[i] - ref_x_[g];
      uy[g] = p.y[i] - ref_y_[g];
    }
    const StrainFit f = fit_affine_strain(ref_x_, ref_y_, ux, uy);
    const double n0 = axis_[0], n1 = axis_[1];
    // Compression positive: the axial strain is minus the normal strain along the axis.
    const double e_axis = f.exx * n0 * n0 + f.eyy * n1 * n1 + 2 * f.exy * n0 * n1;
    const double e_side = f.exx * n1 * n1 + f.eyy * n0 * n0 - 2 * f.exy * n0 * n1;
    double force = 0;
    for (const auto& w : sim.neighbours().walls()) force += std::hypot(w.force[0], w.force[1]);
    const double stress = 0.5 * force / width_;
    time_.push_back(sim.time());
    axial_.push_back(0.0 - e_axis);
    lateral_.push_back(0.0 - e_side);
    stress_.push_back(stress);
    csv_->row({static_cast<double>(sim.step_count()), sim.time(), axial_.back(), lateral_.back(), stress, sim.dt()});
  }

  // (the gauge's positions; the walls' forces are the same on every rank)
  std::optional<std::vector<GlobalId>> sampled_particles() const override { return gauge_; }

  // At a checkpoint its rows so far are on disk, and the checkpoint records the file's size, so
  // that a run killed later resumes from exactly those rows.
  void flush() override {
    if (csv_) csv_->flush();
  }
  std::vector<std::string> files() const override { return {"series.csv"}; }

  void finish(const Simulation& sim, toml::table& summary) override {
    csv_.reset();
    std::vector<double> a, l, s;
    const double from = e_.fit_from * sim.time();
    for (std::size_t k = 0; k < time_.size(); ++k) {
      if (time_[k] < from) continue;
      a.push_back(axial_[k]);
      l.push_back(lateral_[k]);
      s.push_back(stress_[k]);
    }
    summary.insert("block_width", width_);
    summary.insert("gauge_particles", static_cast<std::int64_t>(gauge_.size()));
    summary.insert("strain_axial_final", axial_.back());
    summary.insert("stress_axial_final", stress_.back());
    const LineFit E = fit_line(a, s), nu = fit_line(a, l);
    if (a.size() < 3 || !std::isfinite(E.slope) || !std::isfinite(nu.slope)) {
      fmt::print(stderr, "lsm: elastic: {} samples after elastic.fit_from; moduli not measured "
                         "(lower output.series_interval)\n", a.size());
      return;
    }
    summary.insert("youngs_modulus", E.slope);
    summary.insert("poisson_ratio", -nu.slope);
    summary.insert("youngs_modulus_error", E.slope_error);
    summary.insert("poisson_ratio_error", nu.slope_error);
    summary.insert("fit_samples", static_cast<std::int64_t>(a.size()));
    std::string theory;
    if (regular_) {
      const double E_theory = 2.0 * bond_k_ / std::numbers::sqrt3, nu_theory = 1.0 / 3.0;
      summary.insert("youngs_modulus_theory", E_theory);
      summary.insert("poisson_ratio_theory", nu_theory);
      theory = fmt::format(" (regular lattice: E/theory {:.5f}, nu/theory {:.5f})",
                           E.slope / E_theory, -nu.slope / nu_theory);
    }
    fmt::print("lsm: elastic: Young's modulus {:.5f}, Poisson's ratio {:.5f} (2D){}\n", E.slope,
               -nu.slope, theory);
  }

 private:
  // Two frictionless plates touching the block's ends along y, closing at a speed that reaches
  // elastic.strain at the last step.
  void add_plates(Model& m) const {
    const ParticleStore& p = m.particles;
    double lo = INFINITY, hi = -INFINITY;
    for (std::size_t k = 0; k < p.n_owned; ++k) {
      lo = std::min(lo, p.y[k] - p.radius[k]);
      hi = std::max(hi, p.y[k] + p.radius[k]);
    }
    const double duration = static_cast<double>(std::max<std::int64_t>(steps_, 1)) * dt_;
    const double speed = e_.strain * (hi - lo) / duration;
    m.walls.push_back(Wall{"bottom", {0.0, lo}, {0.0, 1.0}, {0.0, 0.5 * speed}, contact_k_, 0.0, 0.0, {}});
    m.walls.push_back(Wall{"top", {0.0, hi}, {0.0, -1.0}, {0.0, -0.5 * speed}, contact_k_, 0.0, 0.0, {}});
  }

  Config c_;
  bool resumed_;
  ElasticConfig e_;
  std::filesystem::path out_dir_;
  std::int64_t steps_;
  double dt_, bond_k_, contact_k_;
  bool regular_, free_;
  std::array<double, 2> axis_{0, 1};
  double width_ = 0;
  std::vector<GlobalId> gauge_;
  std::vector<double> ref_x_, ref_y_;
  std::vector<double> time_, axial_, lateral_, stress_;
  std::optional<SeriesCsv> csv_;
};

}  // namespace

std::unique_ptr<Experiment> make_elastic(const Config& c, const std::filesystem::path& out_dir,
                                         bool resumed) {
  return std::make_unique<ElasticExperiment>(c, out_dir, resumed);
}

}  // namespace lsm
