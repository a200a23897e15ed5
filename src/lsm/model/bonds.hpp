#pragma once
// Bonds of Eq. (1) as structure of arrays. A broken bond is taken out of the arrays and its pair
// is remembered, so a later contact between the two uses the right r0.
#include <algorithm>
#include <atomic>
#include <cstdint>
#include <cstring>
#include <stdexcept>
#include <utility>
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
  std::vector<std::int8_t> image_x, image_y;  // j's image relative to i (image_x: dead_image, broken)
  std::vector<double> r0, r_cut;
  // Stiffness by class: a model has a handful of distinct k (one per material or grain class),
  // so each bond keeps a 2-byte class index instead of an 8-byte copy.
  std::vector<std::uint16_t> k_class;
  std::vector<double> stiffness;               // k of each class
  std::uint64_t stamp = new_stamp();          // changes with every add, remove and kill
  // Changes when the bonds change, not their liveness (add, remove, compaction; code that edits
  // r0 or r_cut in place takes a new one): the threads' partition and the bond loop's check for
  // values shared by every bond are kept by it.
  std::uint64_t ends_stamp = new_stamp();

  // Slots, dead bonds included: loops over the slots skip those that are not alive().
  std::size_t size() const { return i.size(); }
  // A bond broken by the force pass is marked dead in place (its image_x set to dead_image, which
  // no image reaches), so a step's breaks move nothing; compact() takes the dead out in one pass
  // that keeps the others' order: at neighbour rebuilds and when a sixteenth of the slots are
  // dead (an energy sum books bonds by particle, dead slots or not: forces.hpp, EnergyBook).
  static constexpr std::int8_t dead_image = INT8_MIN;
  bool alive(std::size_t q) const { return image_x[q] != dead_image; }
  std::size_t dead() const { return dead_; }
  std::size_t live() const { return size() - dead_; }
  void kill(std::size_t q) {
    image_x[q] = dead_image;
    ++dead_;
    stamp = new_stamp();
  }
  void compact() {
    if (dead_ == 0) return;
    std::vector<std::size_t> gone;
    gone.reserve(dead_);
    for (std::size_t q = 0; q < size(); ++q)
      if (!alive(q)) gone.push_back(q);
    remove_sorted(gone);
  }
  // Counts the dead slots again (after the arrays were read from a checkpoint).
  void recount_dead() {
    dead_ = static_cast<std::size_t>(std::count(image_x.begin(), image_x.end(), dead_image));
  }
  double k(std::size_t q) const { return stiffness[k_class[q]]; }

  void add(Index a, Index b, std::int8_t ix, std::int8_t iy, double rest, double k, double cut) {
    i.push_back(a); j.push_back(b); image_x.push_back(ix); image_y.push_back(iy);
    r0.push_back(rest); k_class.push_back(class_of(k)); r_cut.push_back(cut);
    stamp = ends_stamp = new_stamp();
  }
  void set_k(std::size_t q, double k) { k_class[q] = class_of(k); }
  void remove(std::size_t b) {  // swaps the last slot in (a dead one stays dead)
    if (!alive(b)) --dead_;
    const std::size_t last = size() - 1;
    i[b] = i[last]; j[b] = j[last]; image_x[b] = image_x[last]; image_y[b] = image_y[last];
    r0[b] = r0[last]; k_class[b] = k_class[last]; r_cut[b] = r_cut[last];
    i.pop_back(); j.pop_back(); image_x.pop_back(); image_y.pop_back();
    r0.pop_back(); k_class.pop_back(); r_cut.pop_back();
    stamp = ends_stamp = new_stamp();
  }
  // Removes the bonds at the ascending indices `gone` in one pass, keeping the others' order (a
  // swap per bond would move the list's tail, far away particles, into every gap).
  void remove_sorted(const std::vector<std::size_t>& gone) {
    if (gone.empty()) return;
    for (const std::size_t q : gone) dead_ -= !alive(q);
    auto squeeze = [&](auto& v) {  // the runs between removed bonds, each moved by one memmove
      std::size_t to = gone[0];
      for (std::size_t g = 0; g < gone.size(); ++g) {
        const std::size_t from = gone[g] + 1, end = g + 1 < gone.size() ? gone[g + 1] : v.size();
        if (end > from) std::memmove(v.data() + to, v.data() + from, (end - from) * sizeof(v[0]));
        to += end - from;
      }
      v.resize(to);
    };
    squeeze(i); squeeze(j); squeeze(image_x); squeeze(image_y); squeeze(r0); squeeze(k_class);
    squeeze(r_cut);
    stamp = ends_stamp = new_stamp();
  }
  void reserve(std::size_t n) {
    i.reserve(n); j.reserve(n); image_x.reserve(n); image_y.reserve(n);
    r0.reserve(n); k_class.reserve(n); r_cut.reserve(n);
  }
  void shrink_to_fit() {
    i.shrink_to_fit(); j.shrink_to_fit(); image_x.shrink_to_fit(); image_y.shrink_to_fit();
    r0.shrink_to_fit(); k_class.shrink_to_fit(); r_cut.shrink_to_fit();
  }

 private:
  std::size_t dead_ = 0;
  std::uint16_t class_of(double k) {
    for (std::size_t c = stiffness.size(); c-- > 0;)  // exact match: the same k is the same class
      if (std::memcmp(&stiffness[c], &k, sizeof k) == 0) return static_cast<std::uint16_t>(c);
    if (stiffness.size() > UINT16_MAX)
      throw std::length_error("more than 65,536 distinct bond stiffnesses");
    stiffness.push_back(k);
    return static_cast<std::uint16_t>(stiffness.size() - 1);
  }
};

// r0 of broken bonds by pair, for the contact rule min(R_i + R_j, bond r0) of MODEL.md section 1:
// a flat array sorted by pair key, with the pairs of the latest breaks appended unsorted until
// merge() (before each neighbour rebuild and checkpoint), instead of a hash node per break.
class BrokenPairs {
 public:
  using Entry = std::pair<std::uint64_t, double>;
  // The first r0 noted for a pair stays (a pair breaks once; a second note changes nothing).
  void add(std::uint64_t key, double r0) { entries_.emplace_back(key, r0); }
  bool empty() const { return entries_.empty(); }
  std::size_t size() const { merge(); return entries_.size(); }
  // r0 of the pair's broken bond, or nullptr.
  const double* find(std::uint64_t key) const {
    const auto end = entries_.begin() + static_cast<std::ptrdiff_t>(sorted_);
    const auto it = std::lower_bound(entries_.begin(), end, key,
                                     [](const Entry& e, std::uint64_t k) { return e.first < k; });
    if (it != end && it->first == key) return &it->second;
    for (std::size_t e = sorted_; e < entries_.size(); ++e)
      if (entries_[e].first == key) return &entries_[e].second;
    return nullptr;
  }
  // Sorts the latest breaks into the array (stable: the first note of a key wins).
  void merge() const {
    if (sorted_ == entries_.size()) return;
    auto by_key = [](const Entry& a, const Entry& b) { return a.first < b.first; };
    const auto mid = entries_.begin() + static_cast<std::ptrdiff_t>(sorted_);
    std::stable_sort(mid, entries_.end(), by_key);
    std::inplace_merge(entries_.begin(), mid, entries_.end(), by_key);
    entries_.erase(std::unique(entries_.begin(), entries_.end(),
                               [](const Entry& a, const Entry& b) { return a.first == b.first; }),
                   entries_.end());
    sorted_ = entries_.size();
  }
  // In key order.
  const std::vector<Entry>& entries() const { merge(); return entries_; }
  void assign(std::vector<Entry> e) {
    entries_ = std::move(e);
    sorted_ = 0;
    merge();
  }
  std::size_t capacity_bytes() const { return entries_.capacity() * sizeof(Entry); }

 private:
  mutable std::vector<Entry> entries_;
  mutable std::size_t sorted_ = 0;
};

}  // namespace lsm
