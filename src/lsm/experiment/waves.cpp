// The waves experiment (EXPERIMENTS.md): a plane pulse in a long strip of regular lattice,
// periodic in y, with absorbing sponges at both ends; receivers at several distances record
// seismograms, and the P and S speeds are the slopes of distance against arrival time
// (MODEL.md section 8: r0 sqrt(9k/8m) and r0 sqrt(3k/8m)).
#include <algorithm>
#include <cmath>
#include <fmt/format.h>

#include "lsm/core/error.hpp"
#include "lsm/experiment/analysis.hpp"
#include "lsm/experiment/experiment.hpp"
#include "lsm/experiment/series.hpp"
#include "lsm/experiment/series_read.hpp"
#include "lsm/model/build.hpp"

namespace lsm {
namespace {

class WavesExperiment : public Experiment {
 public:
  WavesExperiment(const Config& c, std::filesystem::path out_dir, bool resumed)
      : c_(c), w_(c.waves), out_dir_(std::move(out_dir)), resumed_(resumed) {}

  // The pulse is one displacement field u(x) = A exp(-(x - x_s)^2 / 2 w^2), along x (P) and along
  // y (S) at once: along a bond direction the two polarisations do not couple, so the vx traces
  // carry only P and the vy traces only S. A displacement pulse carries no momentum, so the strip
  // is left at rest and the sponges have no drift to absorb.
  void prepare(Model& m) override {
    layout(m);
    ParticleStore& p = m.particles;
    double xmin = INFINITY, xmax = -INFINITY;
    for (std::size_t k = 0; k < p.n_owned; ++k) {
      xmin = std::min(xmin, p.x[k]);
      xmax = std::max(xmax, p.x[k]);
    }
    const double w = w_.pulse_width, L = w_.sponge_width;
    // The sponge: viscosity rising as the square of the depth into it, so it does not reflect.
    for (std::size_t k = 0; k < p.n_owned; ++k) {
      const double depth = std::max({0.0, (xmin + L - p.x[k]) / L, (p.x[k] - (xmax - L)) / L});
      p.damping[k] = std::max(p.damping[k], w_.sponge_damping * depth * depth);
    }
    for (std::size_t k = 0; k < p.n_owned; ++k) {
      const double g = w_.amplitude * std::exp(-0.5 * std::pow((p.x[k] - source_x_) / w, 2));
      p.x[k] += g;
      p.y[k] += g;
    }
  }

  void start(const Simulation& sim) override {
    // Resumed: the same receivers, from the scenario's model as built.
    if (resumed_) layout(build_model(c_));
    std::vector<std::string> columns = {"time"};
    for (std::size_t r = 0; r < receiver_ids_.size(); ++r) {
      columns.push_back(fmt::format("r{}_vx", r));
      columns.push_back(fmt::format("r{}_vy", r));
    }
    if (!resumed_) {
      csv_.emplace(out_dir_ / "seismograms.csv", columns);
      record(sim);
      return;
    }
    // The traces up to the checkpoint are read back; rows the interrupted run wrote after it go.
    const auto rows = read_series_rows(out_dir_ / "seismograms.csv");
    csv_.emplace(out_dir_ / "seismograms.csv", columns);
    for (const auto& row : rows) {
      if (row.size() != columns.size() || row[0] > sim.time() * (1 + 1e-12)) continue;
      csv_->row(row);
      time_.push_back(row[0]);
      for (std::size_t r = 0; r < receiver_ids_.size(); ++r) {
        vx_[r].push_back(row[1 + 2 * r]);
        vy_[r].push_back(row[2 + 2 * r]);
      }
    }
  }

 private:
  // Where the source and the receivers are, from the model as built; checks the run's length.
  void layout(const Model& m) {
    if (!c_.lattice || c_.lattice->angle_deg != 0.0 || c_.boundary_y != Boundary::periodic)
      throw InputError("waves: needs a [lattice] with angle 0 and boundary.y = \"periodic\" "
                       "(a plane wave along x)");
    const ParticleStore& p = m.particles;
    double xmin = INFINITY, xmax = -INFINITY, y_row = INFINITY;
    for (std::size_t k = 0; k < p.n_owned; ++k) {
      xmin = std::min(xmin, p.x[k]);
      xmax = std::max(xmax, p.x[k]);
      y_row = std::min(y_row, p.y[k]);
    }
    const double w = w_.pulse_width, L = w_.sponge_width;
    source_x_ = xmin + L + 3.0 * w;
    const double first = source_x_ + 4.0 * w, last = xmax - L - 2.0 * w;
    if (!(last > first + 2.0))
      throw InputError(fmt::format(
          "lattice.nx: the strip is too short for the sponges (waves.sponge_width {} at each end) "
          "and the pulse (waves.pulse_width {}); make it at least {} particles long",
          L, w, static_cast<int>(std::ceil(2 * L + 9 * w + 3 + 1))));
    // Receivers: the particle of the first row nearest to each of n equally spaced points.
    const int n = static_cast<int>(w_.receivers);
    for (int r = 0; r < n; ++r) {
      const double xr = first + (last - first) * r / std::max(1, n - 1);
      std::size_t best = 0;
      double best_d = INFINITY;
      for (std::size_t k = 0; k < p.n_owned; ++k) {
        if (std::abs(p.y[k] - y_row) > 1e-6 * c_.lattice->spacing) continue;
        if (std::abs(p.x[k] - xr) < best_d) { best_d = std::abs(p.x[k] - xr); best = k; }
      }
      receiver_ids_.push_back(p.gid[best]);
      receiver_xy_.push_back({p.x[best], p.y[best]});
      distances_.push_back(p.x[best] - source_x_);
    }
    // The run must last until the S pulse has passed the farthest receiver.
    const LatticeConfig& lat = *c_.lattice;
    p_theory_ = lat.spacing * std::sqrt(9.0 * c_.bond_k / (8.0 * lat.mass));
    s_theory_ = lat.spacing * std::sqrt(3.0 * c_.bond_k / (8.0 * lat.mass));
    const double needed = (distances_.back() + 5.0 * w) / s_theory_;
    if (static_cast<double>(c_.steps) * c_.dt < needed)
      throw InputError(fmt::format(
          "time.steps: the S pulse passes the farthest receiver at t = {:.4g}; with time.dt = {} "
          "give at least {} steps",
          needed, c_.dt, static_cast<std::int64_t>(std::ceil(needed / c_.dt))));
    time_.reserve(static_cast<std::size_t>(c_.steps) + 1);
    vx_.assign(receiver_ids_.size(), {});
    vy_.assign(receiver_ids_.size(), {});
  }

 public:
  void after_step(const Simulation& sim) override { record(sim); }
  bool reads_every_step() const override { return true; }
  // (the receivers' velocities alone, every step)
  std::optional<std::vector<GlobalId>> sampled_particles() const override { return receiver_ids_; }

  // At a checkpoint its rows so far are on disk, and the checkpoint records the file's size, so
  // that a run killed later resumes from exactly those rows.
  void flush() override {
    if (csv_) csv_->flush();
  }
  std::vector<std::string> files() const override { return {"seismograms.csv"}; }

  void finish(const Simulation&, toml::table& summary) override {
    csv_.reset();  // flushed before the summary says the run is complete
    std::vector<double> tp, ts;
    for (std::size_t r = 0; r < receiver_ids_.size(); ++r) {
      tp.push_back(first_peak_time(time_, vx_[r]));
      ts.push_back(first_peak_time(time_, vy_[r]));
    }
    const LineFit p = wave_speed(distances_, tp), s = wave_speed(distances_, ts);
    toml::array receivers, distances, p_arrivals, s_arrivals;
    for (std::size_t r = 0; r < receiver_ids_.size(); ++r) {
      receivers.push_back(toml::array{receiver_xy_[r][0], receiver_xy_[r][1]});
      distances.push_back(distances_[r]);
      p_arrivals.push_back(tp[r]);
      s_arrivals.push_back(ts[r]);
    }
    summary.insert("source_x", source_x_);
    summary.insert("receivers", std::move(receivers));
    summary.insert("receiver_distances", std::move(distances));
    summary.insert("p_arrivals", std::move(p_arrivals));
    summary.insert("s_arrivals", std::move(s_arrivals));
    if (!std::isfinite(p.slope) || !std::isfinite(s.slope)) {
      fmt::print(stderr, "lsm: waves: no arrival on some receiver; speeds not measured\n");
      return;
    }
    summary.insert("p_wave_speed", p.slope);
    summary.insert("s_wave_speed", s.slope);
    summary.insert("p_wave_speed_error", p.slope_error);
    summary.insert("s_wave_speed_error", s.slope_error);
    summary.insert("p_wave_speed_theory", p_theory_);
    summary.insert("s_wave_speed_theory", s_theory_);
    summary.insert("p_wave_ratio", p.slope / p_theory_);
    summary.insert("s_wave_ratio", s.slope / s_theory_);
    fmt::print("lsm: waves: P speed {:.5f} (theory {:.5f}, ratio {:.5f}), S speed {:.5f} "
               "(theory {:.5f}, ratio {:.5f})\n",
               p.slope, p_theory_, p.slope / p_theory_, s.slope, s_theory_, s.slope / s_theory_);
  }

 private:
  void record(const Simulation& sim) {
    const ParticleStore& p = sim.model().particles;
    std::vector<double> row = {sim.time()};
    time_.push_back(sim.time());
    for (std::size_t r = 0; r < receiver_ids_.size(); ++r) {
      const Index i = p.index_of.at(receiver_ids_[r]);
      vx_[r].push_back(p.vx[i]);
      vy_[r].push_back(p.vy[i]);
      row.push_back(p.vx[i]);
      row.push_back(p.vy[i]);
    }
    csv_->row(row);
  }

  Config c_;
  WavesConfig w_;
  std::filesystem::path out_dir_;
  double source_x_ = 0, p_theory_ = 0, s_theory_ = 0;
  std::vector<GlobalId> receiver_ids_;
  std::vector<std::array<double, 2>> receiver_xy_;
  std::vector<double> distances_;
  std::vector<double> time_;
  std::vector<std::vector<double>> vx_, vy_;
  bool resumed_;
  std::optional<SeriesCsv> csv_;
};

}  // namespace

std::unique_ptr<Experiment> make_waves(const Config& c, const std::filesystem::path& out_dir,
                                         bool resumed) {
  return std::make_unique<WavesExperiment>(c, out_dir, resumed);
}

}  // namespace lsm
