#pragma once
// The stepper: half-step velocity Verlet of MODEL.md section 3 (kick A, drift, topology + forces,
// kick B), with the energy accounts booked as it goes. It never writes files.
#include <cstdint>
#include <optional>
#include <string>

#include "lsm/energy/energy.hpp"
#include "lsm/model/model.hpp"
#include "lsm/neighbour/neighbour_list.hpp"

namespace lsm {

struct Instability {
  std::int64_t step;
  GlobalId particle;
  std::string what;
};

class Simulation {
 public:
  Simulation(Model model, double dt, double skin);

  // One step n -> n+1. want_energy: also evaluate the potential energy at the new positions.
  void step(bool want_energy = false);
  // Energy at the current full step (evaluates U if the last step did not).
  EnergySample energy();
  // NaN or a particle moving more than a quarter spacing per step; checked after every step.
  std::optional<Instability> check_stability() const;

  Model& model() { return model_; }
  const Model& model() const { return model_; }
  const NeighbourList& neighbours() const { return neighbours_; }
  const EnergyAccounts& accounts() const { return accounts_; }
  std::int64_t step_count() const { return step_; }
  double time() const { return time_; }
  double dt() const { return dt_; }
  std::int64_t broken_bonds() const { return broken_total_; }
  // Average stress of the particles over the box area (virial, per unit thickness), in the
  // current configuration: sigma_ab = -(1/A) sum_pairs f_a d_b - (1/A) sum m v_a v_b.
  std::array<double, 3> virial_stress(bool include_kinetic = true) const;

 private:
  void kick(double h, bool first_half);
  void drift();
  void deform_cell();
  void refresh_neighbours();
  double correction_term() const;

  Model model_;
  NeighbourList neighbours_;
  EnergyAccounts accounts_;
  double dt_;
  double time_ = 0;
  double time_carry_ = 0;
  std::int64_t step_ = 0;
  std::int64_t broken_total_ = 0;
  double potential_ = 0;
  bool potential_fresh_ = false;
  bool damped_ = false;
  double max_speed2_ = 0;
};

}  // namespace lsm
