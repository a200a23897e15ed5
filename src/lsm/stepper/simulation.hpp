#pragma once
// The stepper: half-step velocity Verlet of MODEL.md section 3 (kick A, drift, topology + forces,
// kick B), with the energy accounts booked as it goes. It never writes files.
#include <algorithm>
#include <cstdint>
#include <functional>
#include <optional>
#include <string>

#include "lsm/energy/energy.hpp"
#include "lsm/friction/friction_solve.hpp"
#include "lsm/model/model.hpp"
#include "lsm/model/reorder.hpp"
#include "lsm/neighbour/neighbour_list.hpp"
#include "lsm/core/threads.hpp"
#include "lsm/stepper/distribution.hpp"
#include "lsm/stepper/forces.hpp"
#include <memory>

namespace lsm {

struct Instability {
  std::int64_t step;
  GlobalId particle;
  std::string what;
};

// When a neighbour rebuild renumbers the particles (in the order of sort_order: model/reorder.hpp):
// automatic, once their order has scattered (at least four sum blocks, and order_spread above
// sort_threshold: a random order's is the block count, a row order's or the curve's about 1), and
// along the curve at the start too (the builders give rows); never; at every rebuild (tests).
enum class SortMode { automatic, never, always };
inline double sort_threshold(std::size_t blocks) { return std::min(4.0, 0.5 * static_cast<double>(blocks)); }

// How the stepper steps: the step (or its adaptive rule), the skin and the friction solver.
struct StepParams {
  double dt = 0.2;               // fixed step, or dt_max when adaptive
  double skin = 0.3;
  bool adaptive = false;         // dt_n = min(dt_max, alpha r0 / max |v|), at least dt_min
  double alpha = 0.01;
  double dt_min = 1e-4;
  double refine_fraction = 0.0;  // halve dt while more than this fraction of contacts change state
  SortMode sort = SortMode::automatic;
  SortOrder sort_order = SortOrder::rows;  // the order a renumbering gives (model/reorder.hpp)
  std::array<int, 2> sort_grid{1, 1};      // SortOrder::grid's tiles
  FrictionParams friction;
};

// Wall-clock seconds spent in each part of the step, over the run (for the benchmarks).
struct PhaseTimes {
  double forces = 0, friction = 0, neighbour = 0, integration = 0;
  double total() const { return forces + friction + neighbour + integration; }
};

// Friction solves counted over the run.
struct FrictionTotals {
  std::int64_t counts[contact_state_count] = {0, 0, 0, 0, 0};  // contact-kicks in each state
  std::int64_t solves = 0, unconverged = 0, sweeps = 0;
  int sweeps_max = 0;
  double unconverged_residual = 0;  // the largest end residual of those (units of friction.tolerance)
};

// Wall time in the parts of the friction path over the run (for the benchmark; not checkpointed):
// contact build, the solve's parts (FrictionStats), the write-back after each kick.
struct FrictionTimes {
  double build = 0, start = 0, sweeps = 0, lines = 0, polish = 0, classify = 0, write_back = 0;
  double line_build = 0;  // the part of lines that built them
  std::int64_t carried = 0;  // solves that reused the last one's warm start (FrictionCarry)
  std::int64_t builds = 0, kept = 0;  // contact builds, and those that kept the last one's contacts
};

struct CheckpointAccess;  // output/checkpoint.cpp: saves and restores the whole state

class Simulation {
 public:
  Simulation(Model model, const StepParams& params);
  Simulation(Model model, double dt, double skin)
      : Simulation(std::move(model), StepParams{.dt = dt, .skin = skin, .friction = {}}) {}

  // One step n -> n+1. want_energy: also evaluate the potential energy at the new positions.
  // next_follows: the caller's promise that the next call is step() with nothing reading the
  // state before it (no sample, output, checkpoint or change). A plain bonded solid (see
  // chainable) then does its second kick and the next step's first kick and drift block by
  // block inside the force pass, as each block's forces complete: the same bits, one pass over
  // memory a step instead of three (under MPI too, each rank on its blocks). Until that next step,
  // mid_step() is true and the particles hold step n+1's drifted positions and half-kicked
  // velocities.
  void step(bool want_energy = false, bool next_follows = false);
  bool mid_step() const { return pre_kicked_; }
  // The pair list holds every pair's friction memory (else complete_pair_memory first: a serial
  // kick leaves it in the contacts, a shared one on the rank that solved it).
  bool pair_memory_whole() const { return !pair_memory_unstored_ && !share_memory_unstored_ && !pair_memory_partial_; }
  // Energy at the current full step (evaluates U if the last step did not).
  EnergySample energy();
  // Sum of every particle's |v|^2, per sum block of particles, the blocks added in order (the
  // same bits on any rank count; under MPI from the owned particles alone: a collective).
  double speed_square_sum();
  // Per sum block of particles, `per` partial sums that f(k0, k1, out) makes over particles
  // k0..k1 into out (the block's `per` values, zeroed), for every block, block after block:
  // under MPI each rank makes its owned blocks' and they are gathered (a collective). Added in
  // block order, the sums are the same on any rank count (a gouge's velocity profile). The
  // reference is good until the next call of the Simulation (its scratch), which f must not make.
  const std::vector<double>& block_partials(std::size_t per,
                                            const std::function<void(std::size_t, std::size_t, double*)>& f) const;
  // A particle moving more than a quarter spacing per step, checked after every step from the
  // largest speed; full_scan also looks at every particle for NaN (the largest speed skips NaN).
  // Under MPI a scan first syncs the full state (a collective: every rank calls it alike).
  std::optional<Instability> check_stability(bool full_scan = false);
  GlobalId fastest_particle() const;
  // Changes the viscosity of every particle that moves by forces (scripts, stages).
  void set_viscosity(double nu);
  // Loading changes between steps (stages, scripts) of a plate or a wall, by name (InputError if
  // there is none): the imposed velocity, reached linearly over ramp_time (a wall's changes at
  // once); the pressure, which turns force control along the normal on (a plate needs a normal).
  void set_velocity(const std::string& driver, std::array<double, 2> velocity, double ramp_time = 0.0);
  void set_pressure(const std::string& driver, double pressure);
  // A plate's or wall's state for plates.csv: a reference position (a plate's centroid, a point
  // of a wall's line), velocity, the force on it from the sample, its displacement since t = 0.
  struct DriverState {
    std::array<double, 2> position, velocity, force, displacement;
  };
  DriverState driver_state(const std::string& driver) const;

  // Scripted changes (the Python module). Each books its energy so that the budget stays closed:
  // a bond broken by hand gives its stored energy to the fracture account; any other change of
  // the potential energy (a particle moved, or edited through the arrays) is work done on the
  // system; the change of the step correction is bookkeeping.
  bool break_bond(GlobalId a, GlobalId b);
  void displace(const std::vector<GlobalId>& ids, double dx, double dy);
  // After positions were edited directly (numpy views): re-evaluates neighbours, forces, contacts.
  void refresh();
  // Renumbers the particles between steps (particle order[k] becomes k: model/reorder.hpp) as a
  // rebuild that sorts them does (StepParams::sort), then refreshes: for tests, and scripts that
  // want an order of their own. Ids do not change. A collective under MPI.
  void renumber_particles(const std::vector<Index>& order);

  // The step distributed over MPI ranks (stepper/distribution.hpp): each rank then integrates its
  // owned particles only, and the others' state is current only after sync_full_state().
  void set_distribution(std::shared_ptr<StepDistribution> d) { dist_ = std::move(d); full_current_ = true; }
  // Makes every rank's copy of the whole state current (a collective; nothing to do serially or
  // when nothing moved since the last sync). Call it before reading particles between steps.
  void sync_full_state();
  // Before a neighbour rebuild: the positions of every particle on every rank (and the DEM's
  // springs), which the rebuild reads alone; the whole state where friction is on (its memory
  // and contacts are read too) or when the rebuild renumbers the particles (sort_particles).
  void sync_for_rebuild();
  // Under MPI: the positions, velocities and forces of these particles (global ids) and, with
  // `plates`, of the plates' members current on every rank, the others' as they were (a
  // collective; nothing to do serially or when the whole state is current). For a reader of a
  // few particles, as a fault's series sample.
  void sync_particles(const std::vector<GlobalId>& ids, bool plates);
  // Under MPI, after sync_full_state: the pairs' friction memory whole on every rank (a shared
  // kick leaves each rank's own only, FrictionShare), as a checkpoint holds it. A collective.
  void complete_pair_memory();
  bool friction_on() const { return friction_on_; }
  // The friction solver's settings (tolerance, sweeps, line and exact solves) for the steps that
  // follow, e.g. on a state read from a checkpoint; they change how the solve converges only.
  void set_friction_params(const FrictionParams& f) { params_.friction = f; }
  const FrictionParams& friction_params() const { return params_.friction; }

  // (The model may be edited through it: the kicks then check again whether every particle has
  // the same 1/m and nu.)
  Model& model() { coefficients_checked_ = false; return model_; }
  const Model& model() const { return model_; }
  // The pairs' friction memory is put in the list first (store_pair_memory), so these write: call
  // them from one thread, outside a parallel region. The contacts keep their own copy: an edit
  // of a touching pair's memory through the list is not seen by a build that keeps the contacts.
  const NeighbourList& neighbours() const {
    store_pair_memory();
    return neighbours_;
  }
  NeighbourList& neighbours() {
    store_pair_memory();
    return neighbours_;
  }
  const FrictionContacts& contacts() const { return contacts_; }  // of the last kick
  const FrictionTotals& friction_totals() const { return friction_totals_; }
  const PhaseTimes& phase_times() const { return times_; }
  const FrictionTimes& friction_times() const { return friction_times_; }
  std::int64_t particle_sorts() const { return sorts_; }  // renumberings in this invocation
  double dt_min_used() const { return dt_min_used_; }
  double dt_max_used() const { return dt_max_used_; }
  const EnergyAccounts& accounts() const { return accounts_; }
  std::int64_t step_count() const { return step_; }
  double time() const { return time_; }
  double dt() const { return dt_; }
  std::int64_t broken_bonds() const { return broken_total_; }
  // Average stress of the particles over the box area (virial, per unit thickness), in the
  // current configuration: sigma_ab = -(1/A) sum_pairs f_a d_b - (1/A) sum m v_a v_b.
  std::array<double, 3> virial_stress(bool include_kinetic = true) const;

 private:
  friend struct CheckpointAccess;
  struct Blank {};  // an empty simulation that a checkpoint fills in
  Simulation(Blank, const StepParams& params)
      : neighbours_(params.skin), params_(params), dt_(params.dt) {}
  void kick(double h, bool first_half);
  void kick_with_friction(double h, bool first_half);
  // The plates' members take their imposed velocity, in the particles' store or (the frictional
  // kick) in the solve's bodies, `into`.
  void drive_plates(double h, bool first_half, BodyHot* into = nullptr);
  void book_wall_work(double h, bool first_half);
  static std::array<double, 2> imposed_part(const Plate& g, std::array<double, 2> v);
  double kick_normal_load(NormalLoad& load, double h, double fn, bool first_half);
  double normal_force(const Plate& g) const;
  double normal_force(std::size_t wall) const;
  void note_wall_speed();
  void drift();
  void deform_cell();
  void refresh_neighbours(double t);
  void sort_particles();  // at a rebuild, when the order has scattered (StepParams::sort)
  void apply_order(const std::vector<Index>& order);
  void build_contacts();
  std::size_t fill_contacts();                   // the full build: the contacts' count
  bool refill_contacts(FrictionShare* share);    // the last build's contacts again, if they still touch
  bool refill_matches() const;                   // the last build's pairs, laws and particles are the ones now
  const std::vector<Index>& wall_particles();    // every wall's candidates, ascending
  const std::vector<Index>& pair_particles();    // those and every pair's particles, ascending
  std::size_t fill_wall_contacts(std::size_t n, bool& same);
  void complete_geometry();                      // every contact's geometry (after a shared refill)
  void choose_dt();
  template <class Change> void scripted_change(Change&& change, double fracture);
  double correction_term() const;
  // Every particle has the same 1/m and nu (bitwise): the kicks then read them once. Found by a
  // scan after anything that can change them (set_viscosity, the mutable model(), a new state).
  bool uniform_coefficients();
  bool fusable_step() const;
  bool plain_forces() const;  // forces from the particles alone, read by nothing but the kicks
  bool chainable(bool want_energy) const;
  void chained_force_pass(double h);
  void book_second_kick(double loss, double vmax2, double h);
  void finish_drift(bool gathered = false);  // gathered: partials_ hold every rank's already
  void advance_time();
  // Sum blocks this rank integrates: all of them serially.
  std::size_t first_block() const { return dist_ ? dist_->first_block() : 0; }
  std::size_t last_block(std::size_t n) const { return dist_ ? dist_->last_block() : block_count(n); }

  Model model_;
  // (mutable: the pairs' memory kept in the contacts goes to the list before any reader sees it)
  mutable NeighbourList neighbours_;
  EnergyAccounts accounts_;
  StepParams params_;
  double dt_;
  double time_ = 0;
  bool friction_on_ = false;
  FrictionContacts contacts_;
  std::shared_ptr<StepDistribution> dist_;
  bool full_current_ = true;                 // every particle's state is current on this rank
  // The last frictional kick was shared by the ranks (FrictionShare): each holds its own
  // contacts' results and the bodies it needs; sync_full_state gathers the rest.
  bool dem_partial_ = false;  // under MPI: the DEM's shear springs current only on the ranks evaluating them
  bool friction_partial_ = false;
  bool memory_pending_ = false;       // the last shared kick's memory is not in the pair list yet
  mutable bool pair_memory_unstored_ = false;  // a serial kick's pair memory is in the contacts alone
  // A shared kick's pair memory is in the contacts alone, each rank's own (stored when something
  // reads the pair list's: the packing on 2 ranks stored every contact's at every step, 0.23 ms).
  mutable bool share_memory_unstored_ = false;
  bool exchange_after_build_ = false;  // the build's sync gave the positions alone (FrictionShare)
  // A shared build that tries the refill first from the positions this rank holds (its own, its
  // ghosts', its contacts' particles', the wall candidates'): the positions of all only if it fails.
  bool local_refill_ = false;
  std::vector<Index> wall_particles_;
  std::int64_t wall_particles_builds_ = -1;
  std::vector<Index> pair_particles_;
  std::int64_t pair_particles_builds_ = -1;
  std::uint64_t pair_particles_stamp_ = 0;
  std::vector<std::uint8_t> pair_particles_mark_;
  bool pair_memory_partial_ = false;  // some pair's memory is NaN here (another rank's: FrictionShare)
  // Contacts' memory to the pairs and walls (const: the same state, held in the lists too).
  void store_contact_memory(const FrictionShare* share = nullptr, std::size_t from = 0, std::size_t to = std::numeric_limits<std::size_t>::max()) const;
  // A serial kick's pair memory, kept in the contacts, to the pair list (the same state, only
  // where it is held: const).
  void store_pair_memory() const;
  bool plan_shared_contacts(FrictionShare& share);
  mutable std::vector<double> partials_;     // per-block partial sums (threads.hpp), gathered under MPI
  std::vector<double> first_kick_loss_;      // the first kick's loss per block, booked in the drift
  bool first_kick_pending_ = false;
  std::vector<std::int32_t> contact_wall_;   // wall of a contact, -1 for a particle pair
  std::vector<std::int32_t> contact_slot_;   // index in the pair list or the wall's candidates
  std::vector<std::int32_t> touching_;       // build_contacts: touching pairs per block of its order
  std::vector<std::size_t> touching_start_;  // and the blocks' first contacts
  // The last full build (refill_contacts): its pair list, laws and counts; per block of its order
  // the pairs it found apart (apart_, at the block's offset; apart_count_ of them).
  struct BuiltContacts {
    std::uint64_t pairs_stamp = 0;
    double k = 0, mu_s = 0, mu_d = 0;
    std::size_t particles = 0, pair_contacts = 0, contacts = 0;
    bool valid = false;
  } built_;
  std::vector<std::int32_t> apart_;
  std::vector<std::int32_t> apart_count_;
  std::vector<Index> apart_lo_, apart_hi_;  // per block: the lowest and highest particle of its pairs apart
  int refill_wait_ = 0, refill_backoff_ = 0;  // builds left before refill_contacts tries again
  bool geometry_partial_ = false;  // a shared refill left the geometry of others' contacts stale
  bool geometry_positions_ = false;  // the positions are still those of the last build
  std::vector<double> block_sum_, block_max_; // partial sums / maxima per sum block (core/threads.hpp)
  FrictionTotals friction_totals_;
  double recent_sweeps_ = 1;  // sweeps a solve, averaged over the last ~8 solves (replicate_limit)
  std::size_t replicate_limit() const;
  PhaseTimes times_;
  FrictionTimes friction_times_;
  double changed_fraction_ = 0;              // contacts that started, stopped or bounced, last step
  std::int64_t changed_ = 0, contact_kicks_ = 0;
  double wall_speed_ = 0, wall_travel_ = 0;  // fastest wall, and its travel since the last rebuild
  double dt_min_used_ = 0, dt_max_used_ = 0;
  double time_carry_ = 0;
  std::int64_t step_ = 0;
  std::int64_t sorts_ = 0;
  bool sorting_held_ = false;  // renumber_particles' refresh: no sort
  bool sort_at_start_ = false;  // the constructor's rebuild, auto along the curve: sort
  std::int64_t broken_total_ = 0;
  double potential_ = 0;
  bool potential_fresh_ = false;
  bool damped_ = false;
  bool coefficients_checked_ = false, uniform_coefficients_ = false;
  double kick_in_drift_ = 0;   // > 0: the drift does the first kick of this half step
  bool forces_reset_ = false;  // the drift zeroed the forces for this step's force pass
  bool pre_kicked_ = false;    // the previous step's force pass did this step's first kick and drift
  std::vector<double> block_partials_;  // chained pass: both kicks' and the drift's, per block
  std::vector<double> finish_block_seconds_;  // the chained pass's kicks and drift per block (own blocks)
  double finish_seconds_ = 0;          // the chained pass's kicks and drift, wall time
  double max_speed2_ = 0;
};

}  // namespace lsm
