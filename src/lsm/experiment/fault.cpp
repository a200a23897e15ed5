// The stick-slip and gouge experiments (EXPERIMENTS.md, MODEL.md section 5): a [fault] between two
// bonded blocks, periodic in x, the bottom plate driven along x, the top plate loaded along y.
// Shear and normal stress on the fault are the loaded plate's force over the fault length; the
// slip is measured from particle displacements across the fault (blocks' bands next to it), not
// from the stress, so the event catalogue can be checked against the loading stiffness. A gouge
// run adds the velocity profile across the layer, its width, and heat against work.
#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <iterator>
#include <fmt/format.h>
#include <limits>
#include <optional>

#include "lsm/core/error.hpp"
#include "lsm/experiment/analysis.hpp"
#include "lsm/experiment/experiment.hpp"
#include "lsm/experiment/series.hpp"
#include "lsm/experiment/series_read.hpp"
#include "lsm/model/build.hpp"
#include "lsm/model/fault.hpp"
#include "lsm/run/runner.hpp"
#include "lsm/scenario/scenario.hpp"

namespace lsm {
namespace {

const std::vector<std::string> series_columns = {
    "step", "time", "plate_displacement", "slip", "shear_stress", "normal_stress", "friction",
    "broken_bonds", "kinetic", "elastic", "heat", "work", "dt"};
// gouge: the velocity profile of every shearing sample (bin mean), so that a resumed run can
// average the steady part over the whole run.
const std::vector<std::string> profile_columns = {"step", "time", "y", "vx", "count"};

const Plate* plate_named(const Model& m, const std::string& name) {
  for (const Plate& g : m.plates)
    if (g.name == name) return &g;
  return nullptr;
}

class FaultExperiment : public Experiment {
 public:
  FaultExperiment(const Config& c, std::filesystem::path out_dir, bool resumed)
      : c_(c), s_(c.shear), out_dir_(std::move(out_dir)), resumed_(resumed), gouge_(c.experiment == "gouge") {
    if (!c.fault)
      throw InputError(fmt::format("{}: needs a [fault] table (the two blocks and their interface)", c.experiment));
    if (c.boundary_x != Boundary::periodic)
      throw InputError(fmt::format("{}: boundary.x must be \"periodic\" (the fault runs round the box)", c.experiment));
    if (gouge_ && !(c.fault->gouge_thickness > 0))
      throw InputError("gouge: fault.gouge_thickness must be > 0 (the layer between the blocks)");
  }

  void prepare(Model& m) override { setup(m); }

  void start(const Simulation& sim) override {
    if (!resumed_) {
      csv_.emplace(out_dir_ / "series.csv", series_columns);
      if (gouge_) profile_csv_.emplace(out_dir_ / "profiles.csv", profile_columns);
      return;
    }
    // Resumed: the same bands from the model as built, the series up to the checkpoint read back.
    setup(build_model(c_));
    const auto rows = read_series_rows(out_dir_ / "series.csv");
    csv_.emplace(out_dir_ / "series.csv", series_columns);
    for (const auto& row : rows) {
      if (row.size() != series_columns.size() || row[0] > static_cast<double>(sim.step_count())) continue;
      csv_->row(row);
      record(row);
      last_step_ = static_cast<std::int64_t>(row[0]);  // (a run resumed at its last step samples it once)
    }
    if (!gouge_) return;
    // The profiles up to the checkpoint, regrouped by sample.
    const auto prows = read_series_rows(out_dir_ / "profiles.csv");
    profile_csv_.emplace(out_dir_ / "profiles.csv", profile_columns);
    double step = -1;
    for (const auto& row : prows) {
      if (row.size() != profile_columns.size() || row[0] > static_cast<double>(sim.step_count())) continue;
      profile_csv_->row(row);
      if (row[0] != step) {
        profiles_.push_back({std::vector<double>(profile_bins_, 0.0), std::vector<double>(profile_bins_, 0.0)});
        step = row[0];
      }
      const auto b = static_cast<std::ptrdiff_t>(std::lround((row[2] - profile_lo_) / s_.profile_bin - 0.5));
      if (b < 0 || b >= static_cast<std::ptrdiff_t>(profile_bins_)) continue;
      profiles_.back().first[static_cast<std::size_t>(b)] = row[3];
      profiles_.back().second[static_cast<std::size_t>(b)] = row[4];
    }
  }

  void sample(const Simulation& sim) override {
    if (sim.step_count() == last_step_) return;  // the last step of a stage may also be an interval step
    last_step_ = sim.step_count();
    const Model& m = sim.model();
    const Plate* drive = plate_named(m, s_.drive);
    const Plate* load = plate_named(m, s_.load);
    const double L = m.box.length[0];
    const double d = drive->displacement[0];
    // Lower band moves with the drive, upper band with the held top: each displacement is the
    // nearest periodic image of what that rigid motion predicts.
    auto band_mean = [&](const std::vector<GlobalId>& ids, const std::vector<double>& x0, double expect) {
      double sum = 0;
      for (std::size_t k = 0; k < ids.size(); ++k) {
        const double dx = m.particles.x[m.particles.index_of.at(ids[k])] - x0[k] - expect;
        sum += expect + dx - L * std::round(dx / L);
      }
      return sum / static_cast<double>(ids.size());
    };
    const double slip = band_mean(lower_, lower_x0_, d) - band_mean(upper_, upper_x0_, load->displacement[0]);
    const double tau = load->force[0] / L, sigma = load->force[1] / L;
    Simulation& s = const_cast<Simulation&>(sim);  // energy() evaluates U when the step did not
    const EnergySample e = s.energy();
    const std::vector<double> row = {static_cast<double>(sim.step_count()), sim.time(), d, slip, tau, sigma,
                                     sigma != 0 ? tau / sigma : 0.0, static_cast<double>(sim.broken_bonds()),
                                     e.kinetic, e.elastic, e.accounts.heat, e.accounts.work, sim.dt()};
    csv_->row(row);
    record(row);
    const double v = std::abs(drive->drive.at(sim.time())[0]);
    drive_speed_ = std::max(drive_speed_, v);
    if (gouge_ && v > 0) {
      // The velocity profile of this sample, kept so that the steady part can be chosen at the end:
      // per sum block of particles (under MPI each rank its own), the blocks added in order.
      const std::size_t bins = profile_bins_;
      std::vector<double> sum(bins, 0.0), count(bins, 0.0);
      const ParticleStore& p = m.particles;
      const std::vector<double>& part = sim.block_partials(2 * bins, [&](std::size_t k0, std::size_t k1, double* out) {
        for (std::size_t k = k0; k < std::min(k1, p.n_owned); ++k) {
          const double y = p.y[k] - profile_.interface_y(p.x[k]);
          const auto b = static_cast<std::ptrdiff_t>(std::floor((y - profile_lo_) / s_.profile_bin));
          if (b < 0 || b >= static_cast<std::ptrdiff_t>(bins)) continue;
          out[static_cast<std::size_t>(b)] += p.vx[k];
          out[bins + static_cast<std::size_t>(b)] += 1;
        }
      });
      for (std::size_t q = 0; q < part.size(); q += 2 * bins)
        for (std::size_t b = 0; b < bins; ++b) {
          sum[b] += part[q + b];
          count[b] += part[q + bins + b];
        }
      for (std::size_t b = 0; b < profile_bins_; ++b) {
        if (count[b] == 0) continue;
        sum[b] /= count[b];  // the bin mean, as written (a resumed run reads these back)
        profile_csv_->row({row[0], row[1], bin_centre(b), sum[b], count[b]});
      }
      profiles_.push_back({std::move(sum), std::move(count)});
    }
  }

  // A sample reads the two bands and the plates (a gouge's profile sums per block of particles).
  std::optional<std::vector<GlobalId>> sampled_particles() const override {
    std::vector<GlobalId> ids(lower_);
    ids.insert(ids.end(), upper_.begin(), upper_.end());
    return ids;
  }
  bool samples_energy() const override { return true; }

  void flush() override {
    if (csv_) csv_->flush();
    if (profile_csv_) profile_csv_->flush();
  }
  // The drive's fastest speed over the samples (the events' threshold): the samples before the
  // checkpoint are not taken again, nor any at all when it is the run's last step.
  std::vector<double> state() const override { return {drive_speed_}; }
  void restore(const std::vector<double>& state) override {
    if (state.size() != 1) throw InputError("the checkpoint holds no fault experiment's drive speed");
    drive_speed_ = state[0];
  }
  std::vector<std::string> files() const override {
    if (gouge_) return {"series.csv", "profiles.csv"};
    return {"series.csv"};
  }

  void finish(const Simulation& sim, toml::table& summary) override {
    sample(sim);
    flush();
    const double L = sim.model().box.length[0];
    // The shearing part of the run: from the first sample at which the drive moved.
    FaultSeries shear;
    std::size_t first = rows_.time.size();
    for (std::size_t k = 1; k < rows_.time.size(); ++k)
      if (rows_.plate[k] != rows_.plate[k - 1]) { first = k - 1; break; }
    for (std::size_t k = first; k < rows_.time.size(); ++k) {
      shear.time.push_back(rows_.time[k]);
      shear.slip.push_back(rows_.slip[k]);
      shear.stress.push_back(rows_.stress[k]);
      shear.elastic.push_back(rows_.elastic[k]);
      shear.plate.push_back(rows_.plate[k]);
    }
    const std::size_t n = shear.time.size();
    EventCriteria crit;
    crit.slip_rate_threshold = s_.event_threshold * drive_speed_;
    crit.merge_gap = s_.merge_gap;
    crit.fault_length = L;
    const std::vector<SlipEvent> events = n >= 3 && drive_speed_ > 0 ? detect_events(shear, crit) : std::vector<SlipEvent>{};
    {
      SeriesCsv ev(out_dir_ / "events.csv", {"start_time", "duration", "slip", "stress_drop", "energy_released", "size"});
      for (const SlipEvent& e : events)
        ev.row({e.start_time, e.duration, e.slip, e.stress_drop, e.energy_released, e.size});
    }
    std::vector<double> sizes;
    for (const SlipEvent& e : events) sizes.push_back(e.size);
    const double nan = std::numeric_limits<double>::quiet_NaN();
    const PowerLawFit fit = sizes.size() >= 2 ? power_law_exponent(sizes, *std::ranges::min_element(sizes)) : PowerLawFit{nan, nan, 0};
    // The system's stiffness: shear stress against the elastic offset (plate displacement less
    // fault slip) over the quiet stretches, so creep while stuck does not soften it.
    FaultSeries offset = shear;
    for (std::size_t k = 0; k < n; ++k) offset.plate[k] = shear.plate[k] - shear.slip[k];
    const double k_load = events.empty() ? nan : loading_stiffness(offset, events);
    // Means over the steady part of the shearing.
    const std::size_t from = static_cast<std::size_t>(s_.steady_from * static_cast<double>(n));
    double mu_sum = 0, tau_sum = 0, sig_sum = 0;
    std::size_t used = 0;
    for (std::size_t k = first + from; k < rows_.time.size(); ++k, ++used) {
      mu_sum += rows_.friction[k];
      tau_sum += rows_.stress[k];
      sig_sum += rows_.normal[k];
    }
    auto put = [&](const char* key, double v) { summary.insert(key, std::isfinite(v) ? v : nan); };
    summary.insert("events", static_cast<std::int64_t>(events.size()));
    put("size_exponent", fit.alpha);
    put("size_exponent_error", fit.error);
    put("loading_stiffness", k_load);
    put("drive_speed", drive_speed_);
    put("fault_length", L);
    // Mean shear over mean normal stress: a sample's ratio blows up when the blocks part for a moment.
    put("friction_mean", used > 0 && sig_sum != 0 ? tau_sum / sig_sum : nan);
    put("friction_sample_mean", used > 0 ? mu_sum / static_cast<double>(used) : nan);
    put("shear_stress_mean", used > 0 ? tau_sum / static_cast<double>(used) : nan);
    put("normal_stress_mean", used > 0 ? sig_sum / static_cast<double>(used) : nan);
    put("friction_intrinsic_static", c_.mu_s);
    put("friction_intrinsic", c_.mu_d);
    put("slip_total", n > 0 ? shear.slip.back() - shear.slip.front() : nan);
    put("plate_displacement_total", n > 0 ? shear.plate.back() - shear.plate.front() : nan);
    if (n > 0) {
      const double heat = rows_.heat.back() - rows_.heat[first], work = rows_.work.back() - rows_.work[first];
      put("heat_shear", heat);
      put("work_shear", work);
      put("heat_over_work", work != 0 ? heat / work : nan);
    }
    if (gouge_) finish_gouge(summary, first, from);
    // The figures the run came for, printed as the waves' and elastic experiments' are.
    auto fig = [&](const char* key) { return summary[key].value<double>().value_or(nan); };
    if (gouge_) {
      fmt::print("lsm: gouge: steady friction {:.4g} +- {:.2g} (steady: {}), intrinsic mu_s {:.3g}, mu_d {:.3g}, bare fault {:.4g}; "
                 "heat / work {:.3g}, localisation width {:.3g}\n",
                 fig("friction_steady"), fig("friction_steady_std"), summary["steady"].value_or(false) ? "yes" : "no",
                 c_.mu_s, c_.mu_d, fig("friction_bare_fault"), fig("heat_over_work"), fig("localisation_width"));
    } else {
      fmt::print("lsm: stick-slip: {} events (size exponent {:.3g} +- {:.2g}), loading stiffness {:.4g}, friction {:.4g} "
                 "(intrinsic mu_s {:.3g}, mu_d {:.3g}), fault slip {:.4g} over plate travel {:.4g}\n",
                 events.size(), fig("size_exponent"), fig("size_exponent_error"), k_load, fig("friction_mean"), c_.mu_s, c_.mu_d,
                 fig("slip_total"), fig("plate_displacement_total"));
    }
  }

 private:
  struct Rows {
    std::vector<double> time, plate, slip, stress, normal, friction, elastic, heat, work;
  };

  void record(const std::vector<double>& row) {
    rows_.time.push_back(row[1]);
    rows_.plate.push_back(row[2]);
    rows_.slip.push_back(row[3]);
    rows_.stress.push_back(row[4]);
    rows_.normal.push_back(row[5]);
    rows_.friction.push_back(row[6]);
    rows_.elastic.push_back(row[9]);
    rows_.heat.push_back(row[10]);
    rows_.work.push_back(row[11]);
  }

  // The slip bands and the profile's extent, from the model as built.
  void setup(const Model& m) {
    const Plate* drive = plate_named(m, s_.drive);
    const Plate* load = plate_named(m, s_.load);
    if (!drive) throw InputError(fmt::format("shear.drive: no [[plate]] is named '{}'", s_.drive));
    if (!load) throw InputError(fmt::format("shear.load: no [[plate]] is named '{}'", s_.load));
    profile_ = fault_profile(c_);
    const ParticleStore& p = m.particles;
    lower_.clear(); upper_.clear(); lower_x0_.clear(); upper_x0_.clear();
    double lo = std::numeric_limits<double>::infinity(), hi = -lo;
    for (std::size_t k = 0; k < p.n_owned; ++k) {
      const double h = p.y[k] - profile_.interface_y(p.x[k]);
      lo = std::min(lo, h);
      hi = std::max(hi, h);
      if (p.motion_group[k] != free_motion) continue;
      if ((p.tags[k] & tag_lower_block) && h < 0 && h >= -s_.slip_band - 0.5 * c_.fault->gouge_thickness) {
        lower_.push_back(p.gid[k]);
        lower_x0_.push_back(p.x[k]);
      }
      if ((p.tags[k] & tag_upper_block) && h > 0 && h <= s_.slip_band + 0.5 * c_.fault->gouge_thickness) {
        upper_.push_back(p.gid[k]);
        upper_x0_.push_back(p.x[k]);
      }
    }
    if (lower_.empty() || upper_.empty())
      throw InputError("shear.slip_band: no free block particle lies that close to the fault on one side");
    profile_lo_ = lo;
    profile_bins_ = static_cast<std::size_t>(std::ceil((hi - lo) / s_.profile_bin)) + 1;
  }

  double bin_centre(std::size_t b) const { return profile_lo_ + (static_cast<double>(b) + 0.5) * s_.profile_bin; }

  void finish_gouge(toml::table& summary, std::size_t first, std::size_t from) {
    // Time-averaged velocity profile across the layer over the steady part of the shearing.
    std::vector<double> sum(profile_bins_, 0.0), count(profile_bins_, 0.0);
    for (std::size_t k = std::min(from, profiles_.size()); k < profiles_.size(); ++k)
      for (std::size_t b = 0; b < profile_bins_; ++b) {
        sum[b] += profiles_[k].first[b] * profiles_[k].second[b];
        count[b] += profiles_[k].second[b];
      }
    std::vector<double> ys, vs;
    {
      SeriesCsv prof(out_dir_ / "profile.csv", {"y", "vx", "count"});
      for (std::size_t b = 0; b < profile_bins_; ++b) {
        if (count[b] == 0) continue;
        const double y = bin_centre(b);
        ys.push_back(y);
        vs.push_back(sum[b] / count[b]);
        prof.row({y, sum[b] / count[b], count[b]});
      }
    }
    const double nan = std::numeric_limits<double>::quiet_NaN();
    const double width = ys.size() >= 2 ? localisation_width(ys, vs) : nan;
    summary.insert("localisation_width", std::isfinite(width) ? width : nan);
    summary.insert("layer_thickness", c_.fault->gouge_thickness);
    steadiness(summary, first, first + from);
    if (s_.bare_fault) summary.insert("friction_bare_fault", bare_fault_friction());
  }

  // Steady friction: over the steady part (samples from `from` on; with steady_from = 0.5 the last
  // two of four windows of the shearing) the means of its two halves agree, and its linear trend
  // against the plate's travel changes it, within shear.steady_tolerance of its mean, each to
  // within two standard errors. The errors come from the scatter of the steady part's means in
  // eight blocks of equal samples: a small layer's friction wanders by 10-20% from one r0 of travel
  // to the next, so a tolerance met or missed by less than its noise says nothing either way.
  void steadiness(toml::table& summary, std::size_t first, std::size_t from) {
    const double nan = std::numeric_limits<double>::quiet_NaN();
    const std::size_t n = rows_.time.size();
    auto mean_of = [&](std::size_t a, std::size_t b) {  // mean shear over mean normal stress
      double tau = 0, sigma = 0;
      for (std::size_t k = a; k < b; ++k) { tau += rows_.stress[k]; sigma += rows_.normal[k]; }
      return b > a && sigma != 0 ? tau / sigma : nan;
    };
    toml::array windows;  // the shearing in four windows of equal samples (equal travel at speed V)
    for (int w = 0; w < 4; ++w)
      windows.push_back(mean_of(first + (n - first) * w / 4, first + (n - first) * (w + 1) / 4));
    summary.insert("friction_windows", windows);
    const std::size_t half = from + (n - from) / 2;
    const double mean = mean_of(from, n), a = mean_of(from, half), b = mean_of(half, n);
    double var = 0, sigma = 0;
    for (std::size_t k = from; k < n; ++k) {
      var += (rows_.friction[k] - mean) * (rows_.friction[k] - mean);
      sigma += rows_.normal[k] / static_cast<double>(n - from);
    }
    // The trend: shear stress against the plate's travel, over the mean normal stress.
    const std::vector<double> travel(rows_.plate.begin() + static_cast<std::ptrdiff_t>(from), rows_.plate.end());
    std::vector<double> mu(rows_.stress.begin() + static_cast<std::ptrdiff_t>(from), rows_.stress.end());
    for (double& v : mu) v /= sigma;
    const LineFit trend = fit_line(travel, mu);
    const double change = std::abs(b - a) / std::abs(mean);
    const double drift = std::abs(trend.slope * (travel.empty() ? 0.0 : travel.back() - travel.front())) / std::abs(mean);
    // Block means: their line's residual scatter gives the trend's error and the halves' (four
    // blocks each, the error of a difference of two means of four).
    constexpr std::size_t blocks = 8;
    std::vector<double> block_travel, block_mu;
    if (n - from >= 2 * blocks)
      for (std::size_t q = 0; q < blocks; ++q) {
        const std::size_t lo = from + (n - from) * q / blocks, hi = from + (n - from) * (q + 1) / blocks;
        double x = 0;
        for (std::size_t k = lo; k < hi; ++k) x += rows_.plate[k] / static_cast<double>(hi - lo);
        block_travel.push_back(x);
        block_mu.push_back(mean_of(lo, hi));
      }
    const LineFit block_line = block_mu.size() == blocks ? fit_line(block_travel, block_mu) : LineFit{nan, nan, nan, nan, 0};
    const double span = travel.empty() ? 0.0 : travel.back() - travel.front();
    const double drift_error = block_line.slope_error * span / std::abs(mean);
    // The blocks' scatter about their line (a drift does not widen it); a mean of four has 1/4 its variance.
    const double scatter = block_line.rms_residual * std::sqrt(static_cast<double>(blocks) / (blocks - 2));
    const double change_error = scatter * std::sqrt(2.0 / (blocks / 2)) / std::abs(mean);
    auto put = [&](const char* key, double v) { summary.insert(key, std::isfinite(v) ? v : nan); };
    put("friction_steady", mean);
    put("friction_steady_std", n - from >= 2 ? std::sqrt(var / static_cast<double>(n - from - 1)) : nan);
    put("friction_steady_halves_change", change);
    put("friction_steady_halves_change_error", change_error);
    put("friction_steady_trend", drift);
    put("friction_steady_trend_error", drift_error);
    put("steady_tolerance", s_.steady_tolerance);
    summary.insert("steady", std::isfinite(change) && std::isfinite(drift) && std::isfinite(change_error) &&
                                 std::isfinite(drift_error) && change - 2 * change_error < s_.steady_tolerance &&
                                 drift - 2 * drift_error < s_.steady_tolerance);
    // Without the errors: both outright within the tolerance.
    summary.insert("steady_strict", std::isfinite(change) && std::isfinite(drift) && change < s_.steady_tolerance &&
                                        drift < s_.steady_tolerance);
  }

  // The same scenario without its gouge layer, run beside this one (folder bare_fault/), on the
  // run's ranks; its summary comes back in memory on every rank.
  double bare_fault_friction() {
    Config bare = c_;
    // (made in code: its provenance names the gouge's scenario; a checkpoint of it cannot be resumed)
    bare.made_by = c_.made_by.empty() ? "the gouge run's bare-fault companion (its layer removed)"
                                      : c_.made_by + ", its bare-fault companion (its layer removed)";
    bare.made_from_toml = c_.resolved_toml.empty() ? c_.made_from_toml : c_.resolved_toml;
    bare.resolved_toml.clear();
    bare.experiment = "stick-slip";
    bare.fault->gouge_thickness = 0.0;
    if (bare.grains && bare.grains->fill == GrainFill::gouge) bare.grains.reset();  // no layer to cut
    bare.shear.bare_fault = false;
    bare.progress_seconds = 0;
    bare.snapshot_interval = 0;
    bare.checkpoint_interval = 0;
    RunOptions o;
    o.out_dir = out_dir_ / "bare_fault";
    o.overwrite = true;
    o.mpi = ranks_;
    std::string text;
    o.summary = &text;
    o.side_run = true;
    bool stopped = false;  // (a stop whose checkpoint found the energy run away ends unstable: a stop all the same)
    o.stop_seen = &stopped;
    const int rc = run_scenario(bare, o);
    if (rc == exit_interrupted || stopped) throw SideRunInterrupted{};
    if (rc != exit_ok) return std::numeric_limits<double>::quiet_NaN();
    // summary.json is JSON, which toml++ writes but does not read: take the one number.
    const auto at = text.find("\"friction_mean\"");
    const auto colon = at == std::string::npos ? at : text.find(':', at);
    if (colon == std::string::npos) return std::numeric_limits<double>::quiet_NaN();
    return std::strtod(text.c_str() + colon + 1, nullptr);
  }

  Config c_;
  ShearConfig s_;
  std::filesystem::path out_dir_;
  bool resumed_, gouge_;
  FaultProfile profile_;
  std::vector<GlobalId> lower_, upper_;
  std::vector<double> lower_x0_, upper_x0_;
  std::optional<SeriesCsv> csv_, profile_csv_;
  Rows rows_;
  std::int64_t last_step_ = -1;
  double drive_speed_ = 0;
  double profile_lo_ = 0;
  std::size_t profile_bins_ = 0;
  std::vector<std::pair<std::vector<double>, std::vector<double>>> profiles_;
};

}  // namespace

std::unique_ptr<Experiment> make_fault(const Config& c, const std::filesystem::path& out_dir, bool resumed) {
  return std::make_unique<FaultExperiment>(c, out_dir, resumed);
}

}  // namespace lsm
