#pragma once
// Bonds of Eq. (1) as structure of arrays. A broken bond is removed from the arrays (swap with the
// last) and its pair is remembered, so a later contact between the two uses the right r0.
#include <atomic>
#include <cstdint>
#include <unordered_map>
#include <vector>

#include "lsm/core/particles.hpp"

namespace lsm {

inline std::uint64_t pair_key(GlobalId a, GlobalId b) {
  if (a > b) std::swap(a, b);
  return (static_cast<std::uint64_t>(a) << 32) ^ static_cast<std::uint64_t>(b);
}

// A number that no list ever had before: a list takes a new one whenever its pairs change, so a
// cache keyed by it (the threads' partition in stepper/forces.cpp) cannot be stale.
inline std::uint64_t new_stamp() {
  static std::atomic<std::uint64_t> last{0};
  return ++last;
}

struct BondList {
  std::vector<Index> i, j;
  std::vector<std::int8_t> image_x, image_y;  // j's image relative to i
  std::vector<double> r0, k, r_cut;
  std::uint64_t stamp = new_stamp();          // changes with every add and remove

  std::size_t size() const { return i.size(); }

  void add(Index a, Index b, std::int8_t ix, std::int8_t iy, double rest, double stiffness,
           double cut) {
    i.push_back(a); j.push_back(b); image_x.push_back(ix); image_y.push_back(iy);
    r0.push_back(rest); k.push_back(stiffness); r_cut.push_back(cut);
    stamp = new_stamp();
  }
  void remove(std::size_t b) {
    const std::size_t last = size() - 1;
    i[b] = i[last]; j[b] = j[last]; image_x[b] = image_x[last]; image_y[b] = image_y[last];
    r0[b] = r0[last]; k[b] = k[last]; r_cut[b] = r_cut[last];
    i.pop_back(); j.pop_back(); image_x.pop_back(); image_y.pop_back();
    r0.pop_back(); k.pop_back(); r_cut.pop_back();
    stamp = new_stamp();
  }
};

// r0 of broken bonds by pair, for the contact rule min(R_i + R_j, bond r0) of MODEL.md section 1.
using BrokenPairs = std::unordered_map<std::uint64_t, double>;

}  // namespace lsm
