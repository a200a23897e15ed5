// The Python module `lsm`: build or load a scenario, step it, read its particle arrays as numpy
// views (no copy), read the energy accounts, break / tag / move particles, and call back into
// Python every N steps. It drives the same Simulation and the same energy sampling as `lsm run`.
#include <pybind11/functional.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>

#include "lsm/core/error.hpp"
#include "lsm/core/threads.hpp"
#include "lsm/dem/compare.hpp"
#include "lsm/run/runner.hpp"
#include "lsm/scenario/scenario.hpp"
#include "lsm/version.hpp"

namespace py = pybind11;

namespace {

// A simulation with the scenario it came from and the energy balance sampled as `lsm run` does.
class Run {
 public:
  explicit Run(lsm::Config c)
      : config_(refuse_what_is_not_stepped(std::move(c))), sim_(lsm::make_simulation(config_)),
        balance_(1e-20 * static_cast<double>(sim_.model().particles.n_owned) *
                 std::max(config_.bond_k, config_.contact_k) * sim_.model().typical_spacing *
                 sim_.model().typical_spacing) {
    balance_.update(sim_.energy());
  }

  // Stages and experiments are run by `lsm run` (lsm.run_file): the Simulation steps the model
  // alone, and would run neither (an experiment also makes its plates), so their figures would
  // not be lsm run's: refused in one line rather than dropped unsaid.
  static lsm::Config refuse_what_is_not_stepped(lsm::Config c) {
    if (!c.stages.empty())
      throw lsm::InputError(c.name + ": its [[stage]] entries are run by lsm.run_file (or lsm run), not by "
                            "lsm.Simulation, which steps the model alone: remove them to step it from Python");
    if (c.experiment != "none")
      throw lsm::InputError(c.name + ": experiment.type = \"" + c.experiment + "\" is run by lsm.run_file (or lsm run), "
                            "not by lsm.Simulation, which steps the model alone");
    return c;
  }

  // Values written through the views that no step can take: one line naming the array and row.
  void check_arrays() const {
    const auto& p = sim_.model().particles;
    // A fast pass first (a NaN or inf times 0 is NaN: one sum; vectorised), the row only then.
    double any = 0, lightest = std::numeric_limits<double>::infinity();
    for (std::size_t q = 0; q < p.size(); ++q) {
      any += 0.0 * p.x[q] + 0.0 * p.y[q] + 0.0 * p.vx[q] + 0.0 * p.vy[q] + 0.0 * p.mass[q] + 0.0 * p.radius[q];
      lightest = std::min({lightest, p.mass[q], p.radius[q]});
    }
    if (std::isfinite(any) && lightest > 0) return;
    for (std::size_t q = 0; q < p.size(); ++q) {
      const char* bad = !std::isfinite(p.x[q]) ? "x" : !std::isfinite(p.y[q]) ? "y" : !std::isfinite(p.vx[q]) ? "vx"
                      : !std::isfinite(p.vy[q]) ? "vy" : !(std::isfinite(p.mass[q]) && p.mass[q] > 0) ? "mass"
                      : !(std::isfinite(p.radius[q]) && p.radius[q] > 0) ? "radius" : nullptr;
      if (bad)
        throw lsm::InputError(std::string(bad) + "[" + std::to_string(q) + "] (particle id " + std::to_string(p.gid[q]) +
                              "): must be finite" + (bad[0] == 'm' || bad[0] == 'r' ? " and > 0" : ""));
    }
  }

  // Steps n times; samples the energy every output.energy_interval steps (as lsm run does) and
  // calls `callback(self)` every `every` steps. Ctrl-C stops it at the end of a step.
  void step(std::int64_t n, const std::function<void(Run&)>& callback, std::int64_t every) {
    if (n < 0) throw lsm::InputError("step: n must be >= 0, got " + std::to_string(n));
    if (callback && every < 1) throw lsm::InputError("step: every must be >= 1 with a callback, got " + std::to_string(every));
    check_arrays();
    for (std::int64_t k = 0; k < n; ++k) {
      if (PyErr_CheckSignals() != 0) throw py::error_already_set();
      const std::int64_t next = sim_.step_count() + 1;
      const bool sample = next % config_.energy_interval == 0 || next == config_.steps;
      sim_.step(sample);
      if (auto bad = sim_.check_stability())
        throw std::runtime_error("unstable at step " + std::to_string(bad->step) + ", particle " +
                                 std::to_string(bad->particle) + ": " + bad->what);
      if (sample) {
        const lsm::EnergySample s = sim_.energy();
        // (the step's check skips NaN speeds; arrays edited from Python may hold NaN positions)
        if (!std::isfinite(s.total())) {
          const auto worst = sim_.check_stability(true);
          throw std::runtime_error("unstable at step " + std::to_string(sim_.step_count()) + ", particle " +
                                   std::to_string(worst ? worst->particle : sim_.fastest_particle()) +
                                   ": non-finite energy");
        }
        balance_.update(s);
      }
      if (callback && every > 0 && next % every == 0) {
        callback(*this);
        check_arrays();  // (what the callback wrote through the views)
      }
    }
  }
  void run(const std::function<void(Run&)>& callback, std::int64_t every) {
    step(std::max<std::int64_t>(0, config_.steps - sim_.step_count()), callback, every);  // (past it: nothing)
  }

  py::dict energy() {
    const lsm::EnergySample s = sim_.energy();
    py::dict d;
    d["step"] = s.step;
    d["time"] = s.time;
    d["dt"] = s.dt;
    d["kinetic"] = s.kinetic;
    d["elastic"] = s.elastic;
    d["viscous"] = s.accounts.viscous;
    d["fracture"] = s.accounts.fracture;
    d["heat"] = s.accounts.heat;
    d["work"] = s.accounts.work;
    d["correction"] = s.correction;
    d["balance_error"] = balance_.last().corrected;
    d["balance_error_raw"] = balance_.last().raw;
    return d;
  }

  // The figures summary.json gives, for the run so far.
  py::dict summary() const {
    py::dict d;
    d["particles"] = static_cast<std::int64_t>(sim_.model().particles.n_owned);
    d["steps"] = sim_.step_count();
    d["simulated_time"] = sim_.time();
    d["energy_balance_error_max"] = balance_.max_corrected();
    d["energy_balance_error_final"] = balance_.last().corrected;
    d["energy_balance_error_raw_max"] = balance_.max_raw();
    d["broken_bonds"] = sim_.broken_bonds();
    d["heat"] = sim_.accounts().heat;
    d["step_size_min"] = sim_.dt_min_used();
    d["step_size_max"] = sim_.dt_max_used();
    return d;
  }

  lsm::Simulation& sim() { return sim_; }
  const lsm::Config& config() const { return config_; }

 private:
  lsm::Config config_;
  lsm::Simulation sim_;
  lsm::EnergyBalance balance_;
};

// A numpy array that views one of the particle store's vectors; it keeps the Run alive. The
// particle count never changes after a model is built, so the view stays valid.
template <class T>
py::array_t<T> view(std::vector<T>& v, py::object owner) {
  return py::array_t<T>({static_cast<py::ssize_t>(v.size())}, {static_cast<py::ssize_t>(sizeof(T))},
                        v.data(), owner);
}
// The same, read-only: what the engine alone may change (ids, grains).
template <class T>
py::array_t<T> read_only_view(std::vector<T>& v, py::object owner) {
  py::array_t<T> a = view(v, owner);
  a.attr("setflags")(py::arg("write") = false);
  return a;
}

}  // namespace

// `lsm run` from Python: the stages, the experiment and every output file, into `out` (default
// out/<name>); returns summary.json's figures. Ctrl-C stops it with a checkpoint (KeyboardInterrupt).
py::object run_file(const std::string& path, const std::vector<std::string>& overrides, const std::string& out,
                    bool overwrite, int threads) {
  const lsm::Config c = lsm::load_scenario(path, overrides);
  if (threads < 0 || threads > 4096)
    throw lsm::InputError("run_file: threads must be from 1 to 4096 (0: LSM_THREADS, else 1), got " + std::to_string(threads));
  lsm::RunOptions o;
  o.out_dir = out.empty() ? lsm::default_out_dir(c) : std::filesystem::path(out);
  o.overwrite = overwrite;
  o.threads = threads == 0 ? lsm::default_threads() : threads;
  const int before = lsm::threads();
  int code = 0;
  {
    py::gil_scoped_release free;  // (the run touches no Python: other threads go on)
    try {
      code = c.experiment == "dem-compare" ? lsm::run_dem_compare(c, o) : lsm::run_scenario(c, o);
    } catch (...) {
      lsm::set_threads(before);
      throw;
    }
  }
  lsm::set_threads(before);  // (the count is the process's: a Simulation made later keeps its own)
  if (code == lsm::exit_interrupted) {
    PyErr_SetNone(PyExc_KeyboardInterrupt);
    throw py::error_already_set();
  }
  if (code != lsm::exit_ok)
    throw std::runtime_error("run_file: " + path + " went unstable (the line above says where); no summary.json");
  std::ifstream in(o.out_dir / "summary.json");
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  return py::module_::import("json").attr("loads")(text);
}

PYBIND11_MODULE(lsm, m) {
  m.doc() = "The lattice solid model of rock: scenarios, stepping, particle arrays, energy budget.";
  m.attr("__version__") = lsm::version;
  py::register_exception<lsm::InputError>(m, "InputError", PyExc_ValueError);
  py::register_exception<lsm::ScenarioError>(m, "ScenarioError", PyExc_ValueError);

  m.def("run_file", &run_file, py::arg("path"), py::arg("overrides") = std::vector<std::string>{}, py::arg("out") = "",
        py::arg("overwrite") = false, py::arg("threads") = 0,
        "Run a scenario as `lsm run` does (stages, experiment, output files into out, default out/<name>); "
        "returns summary.json's figures.");
  py::class_<Run>(m, "Simulation")
      .def_static(
          "from_file",
          [](const std::string& path, const std::vector<std::string>& overrides) {
            return std::make_unique<Run>(lsm::load_scenario(path, overrides));
          },
          py::arg("path"), py::arg("overrides") = std::vector<std::string>{},
          "Load a scenario file, with optional 'section.key=value' overrides.")
      .def_static(
          "from_toml",
          [](const std::string& text, const std::vector<std::string>& overrides) {
            return std::make_unique<Run>(lsm::parse_scenario_string(text, overrides, "python.toml"));
          },
          py::arg("text"), py::arg("overrides") = std::vector<std::string>{},
          "Build a scenario from TOML text.")
      .def("step", &Run::step, py::arg("n") = 1, py::arg("callback") = nullptr,
           py::arg("every") = 0, "Advance n steps; call callback(sim) every `every` steps.")
      .def("run", &Run::run, py::arg("callback") = nullptr, py::arg("every") = 0,
           "Advance to the scenario's time.steps.")
      .def("energy", &Run::energy, "The energy accounts at the current step.")
      .def("summary", &Run::summary, "The figures that summary.json gives, for the run so far.")
      .def_property_readonly("time", [](Run& r) { return r.sim().time(); })
      .def_property_readonly("step_count", [](Run& r) { return r.sim().step_count(); })
      .def_property_readonly("dt", [](Run& r) { return r.sim().dt(); })
      .def_property_readonly("steps", [](Run& r) { return r.config().steps; })
      .def_property_readonly("particles", [](Run& r) { return r.sim().model().particles.n_owned; })
      .def_property_readonly("broken_bonds", [](Run& r) { return r.sim().broken_bonds(); })
      .def_property_readonly("bonds", [](Run& r) { return r.sim().model().bonds.live(); })
      .def_property_readonly("box", [](Run& r) {
        const auto& b = r.sim().model().box;
        return std::array<double, 4>{b.lo[0], b.lo[1], b.lo[0] + b.length[0], b.lo[1] + b.length[1]};
      })
      .def_property_readonly("x", [](py::object self) { return view(self.cast<Run&>().sim().model().particles.x, self); })
      .def_property_readonly("y", [](py::object self) { return view(self.cast<Run&>().sim().model().particles.y, self); })
      .def_property_readonly("vx", [](py::object self) { return view(self.cast<Run&>().sim().model().particles.vx, self); })
      .def_property_readonly("vy", [](py::object self) { return view(self.cast<Run&>().sim().model().particles.vy, self); })
      .def_property_readonly("fx", [](py::object self) { return view(self.cast<Run&>().sim().model().particles.fx, self); })
      .def_property_readonly("fy", [](py::object self) { return view(self.cast<Run&>().sim().model().particles.fy, self); })
      .def_property_readonly("mass", [](py::object self) { return view(self.cast<Run&>().sim().model().particles.mass, self); })
      .def_property_readonly("radius", [](py::object self) { return view(self.cast<Run&>().sim().model().particles.radius, self); })
      .def_property_readonly("heat_per_particle", [](py::object self) { return view(self.cast<Run&>().sim().model().particles.heat, self); })
      .def_property_readonly("id", [](py::object self) { return read_only_view(self.cast<Run&>().sim().model().particles.gid, self); })
      .def_property_readonly("grain", [](py::object self) { return read_only_view(self.cast<Run&>().sim().model().particles.grain, self); })
      .def_property_readonly("tags", [](py::object self) { return view(self.cast<Run&>().sim().model().particles.tags, self); })
      .def_property_readonly("broken_bonds_per_particle", [](py::object self) { return view(self.cast<Run&>().sim().model().particles.broken_bonds, self); })
      .def("break_bond", [](Run& r, std::int64_t a, std::int64_t b) {
             const auto& p = r.sim().model().particles;
             for (auto g : {a, b})
               if (g < 0 || g > std::numeric_limits<std::int32_t>::max() || p.index_of.find(g) == lsm::IdIndex::none)
                 throw lsm::InputError("no particle has id " + std::to_string(g));
             return r.sim().break_bond(a, b);
           },
           py::arg("a"), py::arg("b"),
           "Break the bond between particles a and b (ids); its stored energy goes to fracture.")
      .def("tag", [](Run& r, const std::vector<std::int64_t>& ids, std::uint32_t bits) {
             auto& p = r.sim().model().particles;
             for (auto g : ids)
               if (p.index_of.find(g) == lsm::IdIndex::none) throw lsm::InputError("no particle has id " + std::to_string(g));
             for (auto g : ids) p.tags[p.index_of.find(g)] |= bits;
           }, py::arg("ids"), py::arg("bits"), "Set tag bits on particles (ids).")
      .def("move", [](Run& r, const std::vector<std::int64_t>& ids, double dx, double dy) {
             r.sim().displace(ids, dx, dy);
           }, py::arg("ids"), py::arg("dx"), py::arg("dy"),
           "Displace particles (ids); the change of potential energy is booked as work.")
      .def("refresh", [](Run& r) { r.check_arrays(); r.sim().refresh(); },
           "Re-evaluate forces and contacts after editing positions through the arrays.")
      .def("renumber", [](Run& r, const std::vector<lsm::Index>& order) { r.sim().renumber_particles(order); },
           py::arg("order"),
           "Renumber the particles: row order[k] becomes row k of every array (ids do not change).")
      .def("set_viscosity", [](Run& r, double nu) { r.sim().set_viscosity(nu); }, py::arg("nu"))
      .def_property("gravity",
           [](Run& r) { return r.sim().model().gravity; },
           [](Run& r, std::array<double, 2> g) {
             if (!std::isfinite(g[0]) || !std::isfinite(g[1])) throw lsm::InputError("gravity: must be finite");
             r.sim().model().gravity = g;
           })
      .def("set_plate_velocity", [](Run& r, const std::string& name, double vx, double vy, double ramp_time) {
             r.sim().set_velocity(name, {vx, vy}, ramp_time);
           }, py::arg("name"), py::arg("vx"), py::arg("vy"), py::arg("ramp_time") = 0.0,
           "Change a plate's (or wall's) imposed velocity, reached over ramp_time; a jump's kinetic energy is booked as work.")
      .def("set_plate_pressure", [](Run& r, const std::string& name, double pressure) {
             for (const auto& g : r.config().plates)  // (as a stage's load: the scenario's check)
               if (g.name == name && !g.normal)
                 throw lsm::InputError("set_plate_pressure: plate '" + name + "' has no normal (give [[plate]] normal)");
             r.sim().set_pressure(name, pressure);
           }, py::arg("name"), py::arg("pressure"),
           "Set a plate's (or wall's) pressure, turning on force control along its normal.");
}
