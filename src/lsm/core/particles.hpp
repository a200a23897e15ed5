#pragma once
// Particle store: structure of arrays, owned particles first, then ghosts (copies of particles owned
// elsewhere: a periodic image or, later, another MPI rank). Every particle keeps a global id for life.
#include <algorithm>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace lsm {

using Index = std::int32_t;      // local index into the store
using GlobalId = std::int64_t;   // never changes, survives migration and checkpoints

inline constexpr std::int16_t free_motion = -1;  // motion_group of a particle integrated by forces

// Local index of each global id. Builders number particles 0..N-1, so a dense table (4 bytes a
// particle) replaces a hash map (35 bytes a particle with its nodes and buckets).
class IdIndex {
 public:
  static constexpr Index none = -1;
  Index find(GlobalId id) const {
    return id >= 0 && static_cast<std::uint64_t>(id) < slot_.size() ? slot_[id] : none;
  }
  bool contains(GlobalId id) const { return find(id) != none; }
  Index at(GlobalId id) const {
    const Index i = find(id);
    if (i == none) throw std::out_of_range("no particle has global id " + std::to_string(id));
    return i;
  }
  void set(GlobalId id, Index i) {
    if (id < 0 || id >= (GlobalId{1} << 31))
      throw std::out_of_range("global id " + std::to_string(id) + " outside 0..2^31-1");
    if (static_cast<std::uint64_t>(id) >= slot_.size()) slot_.resize(id + 1, none);
    count_ += slot_[id] == none;
    slot_[id] = i;
  }
  std::size_t size() const { return count_; }
  bool empty() const { return count_ == 0; }
  // (id, index) in id order: the checkpoint's form.
  std::vector<std::pair<GlobalId, Index>> pairs() const {
    std::vector<std::pair<GlobalId, Index>> out;
    out.reserve(count_);
    for (std::size_t id = 0; id < slot_.size(); ++id)
      if (slot_[id] != none) out.emplace_back(static_cast<GlobalId>(id), slot_[id]);
    return out;
  }
  void assign(const std::vector<std::pair<GlobalId, Index>>& pairs) {
    slot_.clear();
    count_ = 0;
    for (const auto& [id, i] : pairs) set(id, i);
    slot_.shrink_to_fit();
  }
  void shrink_to_fit() { slot_.shrink_to_fit(); }
  std::size_t capacity_bytes() const { return slot_.capacity() * sizeof(Index); }

 private:
  std::vector<Index> slot_;  // slot_[id]: local index, or none
  std::size_t count_ = 0;
};

struct ParticleStore {
  std::vector<double> x, y;       // position (unwrapped between neighbour rebuilds)
  std::vector<double> vx, vy;     // velocity at the current full or half step
  std::vector<double> fx, fy;     // conservative + external force at the current positions
  std::vector<double> mass, radius;  // (no 1/m: the kicks form it, the same bits as a kept copy)
  std::vector<double> damping;    // viscosity coefficient nu of Eq. (2), per particle
  // Global ids, kept in 4 bytes: IdIndex::set allows 0..2^31-1 alone (pair_key packs two in 64 bits).
  std::vector<std::int32_t> gid;
  std::vector<std::int32_t> grain;           // grain id from 0, or -1: in no grain
  std::vector<std::uint32_t> tags;          // bit set of group tags
  std::vector<std::int16_t> motion_group;   // free_motion, or index of the plate
  std::vector<std::int32_t> broken_bonds;   // bonds of this particle that broke
  std::vector<double> heat;                 // frictional heat made at its contacts (half each)
  // Rotation (the DEM of MODEL.md section 7; empty in the lattice solid model, which has none;
  // dem_prepare_rotation sizes them): angular velocity, orientation (unwrapped), torque at the
  // current positions, moment of inertia m R^2/2.
  std::vector<double> omega, theta, torque, inertia;

  std::size_t n_owned = 0;
  std::size_t n_ghost = 0;
  IdIndex index_of;

  std::size_t size() const { return n_owned + n_ghost; }
  // Room for n particles in all, so that a builder that knows its count grows no array twice
  // (push_back's doubling held up to twice each array, and a copy of it, at the model's peak).
  void reserve(std::size_t n) {
    for (auto* v : {&x, &y, &vx, &vy, &fx, &fy, &mass, &radius, &damping, &heat}) v->reserve(n);
    gid.reserve(n); grain.reserve(n); tags.reserve(n); motion_group.reserve(n); broken_bonds.reserve(n);
  }
  void shrink_to_fit() {
    for (auto* v : {&x, &y, &vx, &vy, &fx, &fy, &mass, &radius, &damping, &heat}) v->shrink_to_fit();
    gid.shrink_to_fit(); grain.shrink_to_fit(); tags.shrink_to_fit();
    motion_group.shrink_to_fit(); broken_bonds.shrink_to_fit(); index_of.shrink_to_fit();
  }

  Index add_owned(GlobalId id, double px, double py, double pvx, double pvy, double m, double r,
                  std::uint32_t tag_bits = 0) {
    const auto i = static_cast<Index>(x.size());
    index_of.set(id, i);  // (first: it refuses an id outside the range gid holds, changing nothing)
    x.push_back(px); y.push_back(py); vx.push_back(pvx); vy.push_back(pvy);
    fx.push_back(0); fy.push_back(0);
    mass.push_back(m); radius.push_back(r); damping.push_back(0);
    gid.push_back(static_cast<std::int32_t>(id)); grain.push_back(-1); tags.push_back(tag_bits);
    motion_group.push_back(free_motion); broken_bonds.push_back(0); heat.push_back(0);
    ++n_owned;
    return i;
  }
};

}  // namespace lsm
