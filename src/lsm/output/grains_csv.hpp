#pragma once
// Per-grain outputs (MODEL.md section 6): each grain's size, centre of mass, rotation angle and
// angular velocity, both from its particles' linear motion, and the pieces it has broken into.
// grains.csv has one row per grain and series sample; the summary gets the totals.
#include <cstdint>
#include <filesystem>
#include <memory>
#include <optional>
#include <vector>

#include <toml++/toml.h>

#include "lsm/experiment/series.hpp"
#include "lsm/model/model.hpp"

namespace lsm {

struct GrainState {
  std::vector<std::int64_t> size;
  std::vector<double> x, y;        // centre of mass
  std::vector<double> angle;       // rad, counter-clockwise, unwrapped between samples
  std::vector<double> omega;       // angular momentum about the centre of mass / moment of inertia
  std::vector<std::int32_t> pieces;  // connected pieces through the grain's own bonds (1: intact)
};

// Measures the grains of a model against its state as built. The angle is the best-fit rigid
// rotation of the particles' offsets from the centre of mass, atan2(sum m r0 x r, sum m r0 . r),
// unwrapped by continuity (a grain must turn less than pi between samples).
class GrainTracker {
 public:
  explicit GrainTracker(const Model& as_built);
  std::size_t grains() const { return start_.empty() ? 0 : start_.size() - 1; }
  const GrainState& measure(const Model& m);
  void set_angles(const std::vector<double>& angles) { state_.angle = angles; }  // a resumed run
  const GrainState& state() const { return state_; }
  const std::vector<GlobalId>& member_ids() const { return member_id_; }  // what measure reads

 private:
  // Offset of member particle k from the grain's first member, through the nearest periodic image.
  void offsets(const Model& m, std::size_t g, std::vector<double>& dx, std::vector<double>& dy) const;
  std::vector<std::size_t> start_;   // members of grain g: member_[start_[g] .. start_[g+1])
  std::vector<Index> member_;        // their present indices
  std::vector<GlobalId> member_id_;
  std::vector<double> rx_, ry_;      // reference offsets from the centre of mass, by member
  GrainState state_;
  std::vector<double> dx_, dy_;
  std::vector<Index> parent_;
};

// grains.csv: step, time, grain, size, x, y, angle, angular_velocity, pieces; written at each
// series sample when the model has grains.
class GrainsCsv {
 public:
  GrainsCsv(const std::filesystem::path& path, const Model& as_built, bool append);
  bool active() const { return tracker_.grains() > 0; }
  // The particles a write reads (the grains' members: their positions and velocities).
  const std::vector<GlobalId>& particle_ids() const { return tracker_.member_ids(); }
  void write(const Model& m, std::int64_t step, double time, double time_scale);
  void flush();
  // grains, grain_size_mean, grains_broken (in more than one piece), grain_rotation_rms and _max
  // (rad), grain_angular_velocity_rms.
  void summarise(const Model& m, double time_scale, toml::table& summary);

 private:
  GrainTracker tracker_;
  std::optional<SeriesCsv> csv_;
};

}  // namespace lsm
