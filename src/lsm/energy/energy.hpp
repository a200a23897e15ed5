#pragma once
// The energy budget of MODEL.md section 4: cumulative accounts and the balance errors.
#include <algorithm>
#include <cmath>
#include <cstdint>

namespace lsm {

// Accounts accumulated step by step by the stepper.
struct EnergyAccounts {
  double viscous = 0;      // D: removed by viscosity
  double fracture = 0;     // B: stored in bonds when they broke
  double heat = 0;         // Q: frictional heat
  double work = 0;         // W: done on the system by imposed motion, body forces, the cell
  double bookkeeping = 0;  // change of the step correction caused by changes of dt or of the cell
};

// The state at one full step.
struct EnergySample {
  std::int64_t step = 0;
  double time = 0, dt = 0;
  double kinetic = 0, elastic = 0;
  double kinetic_rotational = 0;  // the discs' spin (DEM), already inside kinetic
  double correction = 0;  // (dt^2/8) sum |F|^2/m: velocity Verlet conserves K + U - correction
  EnergyAccounts accounts;

  double total() const {
    return kinetic + elastic - correction + accounts.viscous + accounts.fracture + accounts.heat -
           accounts.work - accounts.bookkeeping;
  }
  double total_raw() const {
    return kinetic + elastic + accounts.viscous + accounts.fracture + accounts.heat - accounts.work;
  }
  double scale() const {
    return kinetic + elastic + accounts.viscous + accounts.fracture + accounts.heat +
           std::abs(accounts.work);
  }
};

// Relative balance errors |E - E0| / S, S the largest scale reached so far. S never goes below
// `scale_floor`, so a system whose energies are all round-off (a lattice at rest) reports ~0.
struct CheckpointAccess;

class EnergyBalance {
 public:
  struct Errors { double corrected = 0, raw = 0; };
  explicit EnergyBalance(double scale_floor = 0) : scale_(scale_floor) {}

  Errors update(const EnergySample& s) {
    if (!started_) { e0_ = s.total(); e0_raw_ = s.total_raw(); started_ = true; }
    scale_ = std::max(scale_, s.scale());
    Errors e;
    if (scale_ > 0) {
      e.corrected = std::abs(s.total() - e0_) / scale_;
      e.raw = std::abs(s.total_raw() - e0_raw_) / scale_;
    }
    max_corrected_ = std::max(max_corrected_, e.corrected);
    max_raw_ = std::max(max_raw_, e.raw);
    last_ = e;
    return e;
  }
  // The errors update would give, leaving the balance as it is (a check between samples).
  Errors peek(const EnergySample& s) const {
    EnergyBalance b = *this;
    return b.update(s);
  }
  double max_corrected() const { return max_corrected_; }
  double max_raw() const { return max_raw_; }
  Errors last() const { return last_; }

 private:
  friend struct CheckpointAccess;
  bool started_ = false;
  double e0_ = 0, e0_raw_ = 0, scale_ = 0, max_corrected_ = 0, max_raw_ = 0;
  Errors last_;
};

}  // namespace lsm
