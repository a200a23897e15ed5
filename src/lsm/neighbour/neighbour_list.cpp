#include "lsm/neighbour/neighbour_list.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <type_traits>

#include "lsm/core/threads.hpp"

namespace lsm {
namespace {

struct Grid {
  std::array<double, 2> lo{}, cell{};
  std::array<int, 2> n{};
  std::array<bool, 2> periodic{};

  int coord(int a, double p) const {
    int c = static_cast<int>(std::floor((p - lo[a]) / cell[a]));
    return std::clamp(c, 0, n[a] - 1);
  }
};

// Cells at least `range` wide covering the particles (the box on periodic axes).
Grid make_grid(const ParticleStore& p, const Box& box, double range) {
  Grid g;
  const std::size_t n = p.size();
  for (int a = 0; a < 2; ++a) {
    const auto& pos = a == 0 ? p.x : p.y;
    double lo, hi;
    if (box.periodic[a]) {
      lo = box.lo[a];
      hi = box.lo[a] + box.length[a];
    } else {
      lo = std::numeric_limits<double>::max();
      hi = std::numeric_limits<double>::lowest();
      for (std::size_t k = 0; k < n; ++k) { lo = std::min(lo, pos[k]); hi = std::max(hi, pos[k]); }
      if (n == 0) { lo = 0; hi = 1; }
    }
    const double extent = std::max(hi - lo, range);
    // Cap the cell count near the particle count so a particle flung far away cannot blow memory.
    const double max_cells = std::max(1.0, std::sqrt(4.0 * static_cast<double>(n) + 16.0));
    int cells = static_cast<int>(std::floor(extent / range));
    cells = std::clamp(cells, 1, static_cast<int>(max_cells));
    g.lo[a] = lo;
    g.n[a] = cells;
    g.cell[a] = extent / cells;
    g.periodic[a] = box.periodic[a];
  }
  return g;
}

// Particles by cell: head[c] is the first particle in cell c, next[k] the one after k (in index
// order, so that a particle's pairs come out in the same order however the i are split).
Grid cell_lists(const ParticleStore& p, const Box& box, double range, std::vector<Index>& head,
                std::vector<Index>& next) {
  const Grid g = make_grid(p, box, range);
  const std::size_t n = p.size();
  head.assign(static_cast<std::size_t>(g.n[0]) * g.n[1], -1);
  next.assign(n, -1);
  for (std::size_t k = n; k-- > 0;) {
    const int c = g.coord(0, p.x[k]) + g.n[0] * g.coord(1, p.y[k]);
    next[k] = head[c];
    head[c] = static_cast<Index>(k);
  }
  return g;
}

// Calls visit(i, j, ix, iy, r2) once for every j > i closer than range.
template <class Visit>
void close_pairs_of(Index i, const ParticleStore& p, const Box& box, const Grid& g,
                    const std::vector<Index>& head, const std::vector<Index>& next, double range2,
                    Visit&& visit) {
  const int cx = g.coord(0, p.x[i]), cy = g.coord(1, p.y[i]);
  int cells[9];
  int nc = 0;
  for (int dy = -1; dy <= 1; ++dy) {
    int y = cy + dy;
    if (y < 0 || y >= g.n[1]) {
      if (!g.periodic[1]) continue;
      y = (y + g.n[1]) % g.n[1];
    }
    for (int dx = -1; dx <= 1; ++dx) {
      int x = cx + dx;
      if (x < 0 || x >= g.n[0]) {
        if (!g.periodic[0]) continue;
        x = (x + g.n[0]) % g.n[0];
      }
      const int c = x + g.n[0] * y;
      // With fewer than three cells on a periodic axis a cell is its own neighbour twice.
      if (std::find(cells, cells + nc, c) == cells + nc) cells[nc++] = c;
    }
  }
  for (int q = 0; q < nc; ++q) {
    for (Index j = head[cells[q]]; j >= 0; j = next[j]) {
      if (j <= i) continue;
      double dx = p.x[j] - p.x[i], dy = p.y[j] - p.y[i];
      const std::int8_t ix = box.nearest_image(0, dx), iy = box.nearest_image(1, dy);
      dx += ix * box.length[0];
      dy += iy * box.length[1];
      const double r2 = dx * dx + dy * dy;
      if (r2 < range2) visit(i, j, ix, iy, r2);
    }
  }
}

// Calls visit(i, j, ix, iy, r2) once for every pair i < j closer than range.
template <class Visit>
void for_each_close_pair(const ParticleStore& p, const Box& box, double range,
                         std::vector<Index>& head, std::vector<Index>& next, Visit&& visit) {
  const Grid g = cell_lists(p, box, range, head, next);
  const std::size_t n = p.size();
  for (std::size_t ii = 0; ii < n; ++ii)
    close_pairs_of(static_cast<Index>(ii), p, box, g, head, next, range * range, visit);
}

double max_radius(const ParticleStore& p) {
  double r = 0;
  for (std::size_t k = 0; k < p.size(); ++k) r = std::max(r, p.radius[k]);
  return r;
}

}  // namespace

PairList NeighbourList::all_pairs_within(const ParticleStore& p, const Box& box, double range) {
  PairList out;
  std::vector<Index> head, next;
  for_each_close_pair(p, box, range, head, next,
                      [&](Index i, Index j, std::int8_t ix, std::int8_t iy, double) {
                        out.add(i, j, ix, iy, p.radius[i] + p.radius[j]);
                      });
  return out;
}

void NeighbourList::for_each_pair_within(const ParticleStore& p, const Box& box, double range,
                                         const std::function<void(Index, Index, std::int8_t, std::int8_t)>& visit) {
  std::vector<Index> head, next;
  for_each_close_pair(p, box, range, head, next,
                      [&](Index i, Index j, std::int8_t ix, std::int8_t iy, double) { visit(i, j, ix, iy); });
}

void NeighbourList::build(ParticleStore& p, const Box& box, BondList& bonds,
                          const BrokenPairs& broken, const std::vector<Wall>& walls, double time) {
  const std::size_t n = p.size();
  bonds.compact();  // the bonds broken since the last rebuild leave the list (and its exclusions)
  auto wrap = [&](std::size_t k) {
    p.x[k] = box.wrap(0, p.x[k]);
    p.y[k] = box.wrap(1, p.y[k]);
  };
  if (threads() > 1 && n > sum_block) {  // (no region of one thread: for_blocks)
#pragma omp parallel for schedule(static) num_threads(threads())
    for (std::size_t k = 0; k < n; ++k) wrap(k);
  } else {
    for (std::size_t k = 0; k < n; ++k) wrap(k);
  }
  for (int a = 0; a < 2; ++a) {
    if (box.periodic[a] && box.length[a] <= 2.0 * (2.0 * max_radius(p) + skin_))
      throw std::runtime_error("boundary: periodic box is too small for the contact range + skin");
  }
  // Bonds are short, so wrapping moves their image to the nearest one.
  for (std::size_t b = 0; b < bonds.size(); ++b) {
    const Index i = bonds.i[b], j = bonds.j[b];
    bonds.image_x[b] = box.nearest_image(0, p.x[j] - p.x[i]);
    bonds.image_y[b] = box.nearest_image(1, p.y[j] - p.y[i]);
  }
  // Bonded partners of each particle (CSR), to leave bonded pairs out of the list. This and the
  // build's other working arrays (cells, the friction memory by pair, the threads' parts) live
  // for the build alone: kept between builds they cost 36 bytes a particle on the bonded
  // lattice, a sixth of its state, and more with friction, for allocations that a build's
  // cost dwarfs.
  std::vector<Index> bond_offset(n + 1, 0), bond_partner;
  for (std::size_t b = 0; b < bonds.size(); ++b) { ++bond_offset[bonds.i[b] + 1]; ++bond_offset[bonds.j[b] + 1]; }
  for (std::size_t k = 0; k < n; ++k) bond_offset[k + 1] += bond_offset[k];
  bond_partner.resize(bond_offset[n]);
  {
    std::vector<Index> fill(bond_offset.begin(), bond_offset.end() - 1);
    for (std::size_t b = 0; b < bonds.size(); ++b) {
      bond_partner[fill[bonds.i[b]]++] = bonds.j[b];
      bond_partner[fill[bonds.j[b]]++] = bonds.i[b];
    }
  }
  cutoff_ = 2.0 * max_radius(p) + skin_;
  // Pairs that carry friction memory keep it through the rebuild (looked up by global ids).
  std::unordered_map<std::uint64_t, Memory> memory;
  for (std::size_t q = 0; q < pairs_.size(); ++q)
    if (pairs_.prior[q] != 0 || pairs_.friction[q] != 0)
      memory.emplace(pair_key(p.gid[pairs_.i[q]], p.gid[pairs_.j[q]]), Memory{pairs_.prior[q], pairs_.friction[q]});
  // Threads take contiguous ranges of i, each into its own part; the parts are joined in order,
  // so the list is the same for any thread count.
  broken.merge();  // the latest breaks sorted in, so each lookup is a binary search
  std::vector<Index> cell_start, cell_next;
  const Grid g = cell_lists(p, box, cutoff_, cell_start, cell_next);
  const int chunks = std::max(1, std::min(threads(), static_cast<int>(n / 4096) + 1));
  // One thread writes the list itself (no second copy of it in memory).
  std::vector<PairList> parts(chunks > 1 ? chunks : 0);
  pairs_.clear();
  const double range2 = cutoff_ * cutoff_;
#pragma omp parallel for schedule(static, 1) num_threads(chunks)
  for (int t = 0; t < chunks; ++t) {
    PairList& out = chunks > 1 ? parts[t] : pairs_;
    out.clear();
    const std::size_t i0 = n * t / chunks, i1 = n * (t + 1) / chunks;
    for (std::size_t ii = i0; ii < i1; ++ii)
      close_pairs_of(static_cast<Index>(ii), p, box, g, cell_start, cell_next, range2,
                     [&](Index i, Index j, std::int8_t ix, std::int8_t iy, double) {
        for (Index q = bond_offset[i]; q < bond_offset[i + 1]; ++q)
          if (bond_partner[q] == j) return;
        double r0 = p.radius[i] + p.radius[j];
        if (!broken.empty()) {
          if (const double* b = broken.find(pair_key(p.gid[i], p.gid[j]))) r0 = std::min(r0, *b);
        }
        std::int8_t prior = 0;
        double friction = 0.0;
        if (!memory.empty()) {
          const auto m = memory.find(pair_key(p.gid[i], p.gid[j]));
          // (as it is if i and j swapped, after a renumbering: the tangent t and the side that
          // f t acts on both turn, so f and the slip u = (v_j - v_i) . t do not)
          if (m != memory.end()) {
            prior = m->second.prior;
            friction = m->second.friction;
          }
        }
        out.i.push_back(i); out.j.push_back(j); out.image_x.push_back(ix); out.image_y.push_back(iy);
        out.r0.push_back(r0); out.prior.push_back(prior); out.friction.push_back(friction);
      });
  }
  for (const PairList& part : parts) {
    auto join = [](auto& to, const auto& from) { to.insert(to.end(), from.begin(), from.end()); };
    join(pairs_.i, part.i); join(pairs_.j, part.j); join(pairs_.image_x, part.image_x);
    join(pairs_.image_y, part.image_y); join(pairs_.r0, part.r0); join(pairs_.prior, part.prior);
    join(pairs_.friction, part.friction);
  }
  pairs_.stamp = new_stamp();
  // Wall candidates: particles within their radius + skin of the wall, memory kept by global id.
  walls_.resize(walls.size());
  for (std::size_t w = 0; w < walls.size(); ++w) {
    WallCandidates& c = walls_[w];
    std::unordered_map<GlobalId, std::pair<std::int8_t, double>> kept;
    for (std::size_t q = 0; q < c.particle.size(); ++q)
      if (c.prior[q] != 0 || c.friction[q] != 0)
        kept.emplace(p.gid[c.particle[q]], std::make_pair(c.prior[q], c.friction[q]));
    c.particle.clear(); c.prior.clear(); c.friction.clear();
    for (std::size_t k = 0; k < n; ++k) {
      if (walls[w].distance(p.x[k], p.y[k], time) >= p.radius[k] + skin_) continue;
      c.particle.push_back(static_cast<Index>(k));
      const auto it = kept.find(p.gid[k]);
      c.prior.push_back(it == kept.end() ? 0 : it->second.first);
      c.friction.push_back(it == kept.end() ? 0.0 : it->second.second);
    }
  }
  // Kept from the lowest corner of the particles, so that the rounding grows with the model's
  // size, not with its distance from the origin (3 x 10^6 r0 away, it would pass the skin).
  x_ref_.resize(n);
  y_ref_.resize(n);
  ref_x0_ = ref_y0_ = 0;
  for (std::size_t k = 0; k < n; ++k) {
    ref_x0_ = k == 0 ? p.x[k] : std::min(ref_x0_, p.x[k]);
    ref_y0_ = k == 0 ? p.y[k] : std::min(ref_y0_, p.y[k]);
  }
  double extent = 0;
  for (std::size_t k = 0; k < n; ++k) {
    x_ref_[k] = static_cast<float>(p.x[k] - ref_x0_);
    y_ref_[k] = static_cast<float>(p.y[k] - ref_y0_);
    extent = std::max({extent, p.x[k] - ref_x0_, p.y[k] - ref_y0_});
  }
  // Rounding to nearest float moves a coordinate by at most 2^-24 of its size; both at once by
  // sqrt(2) times that; the offsets, here and in the check, round by at most a double's ulp of
  // the extent and the skin, which the bound's 2^-23 instead of 2^-24 covers.
  ref_error_ = std::sqrt(2.0) * std::ldexp(extent + skin_, -23);
  bound_ = 0;
  ++builds_;
}

void NeighbourList::renumber(const std::vector<Index>& new_of_old) {
  auto to = [&](Index& k) { k = new_of_old[static_cast<std::size_t>(k)]; };
  for (Index& k : pairs_.i) to(k);
  for (Index& k : pairs_.j) to(k);
  for (WallCandidates& c : walls_)
    for (Index& k : c.particle) to(k);
  pairs_.stamp = new_stamp();  // (the reference positions: the build that follows takes them anew)
}

bool NeighbourList::order_pairs() {
  PairList& pl = pairs_;
  if (pl.stamp == ordered_stamp_) return false;  // unchanged since the last look
  const std::size_t n = pl.size();
  const Index* first = pl.i.data();
  std::size_t sorted = n == 0 ? 0 : 1;  // the longest prefix in order of the first particle
  while (sorted < n && first[sorted - 1] <= first[sorted]) ++sorted;
  const std::size_t tail = n - sorted;
  if (tail < 256 || tail * 8 <= n) {
    ordered_stamp_ = pl.stamp;
    return false;
  }
  // The tail (runs in bond order, one per step with breaks) sorted stably, then merged after the
  // prefix's pairs of the same first particle.
  std::vector<std::uint32_t> order(n);
  for (std::size_t q = 0; q < n; ++q) order[q] = static_cast<std::uint32_t>(q);
  auto by_first = [&](std::uint32_t a, std::uint32_t b) { return first[a] < first[b]; };
  std::stable_sort(order.begin() + sorted, order.end(), by_first);
  std::inplace_merge(order.begin(), order.begin() + sorted, order.end(), by_first);
  auto permute = [&](auto& v) {
    using T = typename std::decay_t<decltype(v)>::value_type;
    std::vector<T> moved(n);
    for (std::size_t q = 0; q < n; ++q) moved[q] = v[order[q]];
    v.swap(moved);
  };
  permute(pl.i); permute(pl.j); permute(pl.image_x); permute(pl.image_y); permute(pl.r0);
  permute(pl.prior); permute(pl.friction);
  pl.stamp = ordered_stamp_ = new_stamp();
  ++orders_;
  return true;
}

bool NeighbourList::note_step_displacement(double d) {
  bound_ += d;
  return bound_ > 0.5 * skin_;
}

double NeighbourList::max_displacement_since_build(const ParticleStore& p) const {
  return max_displacement_since_build(p, 0, x_ref_.size());
}

double NeighbourList::max_displacement_since_build(const ParticleStore& p, std::size_t k0, std::size_t k1) const {
  double m2 = 0;  // a max: the same for any thread count
  k1 = std::min(k1, x_ref_.size());
  auto moved2 = [&](std::size_t k) {
    const double dx = (p.x[k] - ref_x0_) - x_ref_[k], dy = (p.y[k] - ref_y0_) - y_ref_[k];
    return dx * dx + dy * dy;
  };
  if (threads() > 1 && k1 > k0 + sum_block) {  // (no region of one thread: for_blocks)
#pragma omp parallel for schedule(static) num_threads(threads()) reduction(max : m2)
    for (std::size_t k = k0; k < k1; ++k) m2 = std::max(m2, moved2(k));
  } else {
    for (std::size_t k = k0; k < k1; ++k) m2 = std::max(m2, moved2(k));
  }
  return std::sqrt(m2) + ref_error_;
}

}  // namespace lsm
