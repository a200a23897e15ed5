#include "lsm/model/reorder.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <stdexcept>
#include <utility>

#include <fmt/format.h>

#include "lsm/core/error.hpp"
#include "lsm/core/threads.hpp"

namespace lsm {
namespace {

// The range of a coordinate: the box on a periodic axis, else the particles' extent.
std::pair<double, double> extent(const ParticleStore& p, const Box& box, int a) {
  if (box.periodic[a]) return {box.lo[a], box.lo[a] + box.length[a]};
  const auto& v = a == 0 ? p.x : p.y;
  double lo = std::numeric_limits<double>::max(), hi = std::numeric_limits<double>::lowest();
  for (std::size_t k = 0; k < p.size(); ++k) {
    lo = std::min(lo, v[k]);
    hi = std::max(hi, v[k]);
  }
  return p.size() == 0 ? std::pair{0.0, 0.0} : std::pair{lo, hi};
}

// Distance along the Hilbert curve of cell (x, y) on a 2^bits square (the classic recursion: the
// quadrant's rank on the curve, then the cell's position in the quadrant turned to the curve's
// orientation there).
std::uint64_t hilbert_index(std::uint32_t x, std::uint32_t y, int bits) {
  const std::uint32_t last = (std::uint32_t{1} << bits) - 1;
  std::uint64_t d = 0;
  for (std::uint32_t s = std::uint32_t{1} << (bits - 1); s > 0; s >>= 1) {
    const std::uint32_t rx = (x & s) ? 1 : 0, ry = (y & s) ? 1 : 0;
    d += static_cast<std::uint64_t>(s) * s * ((3 * rx) ^ ry);
    if (ry == 0) {  // the lower quadrants are reflected and transposed (the upper ones keep the curve's turn)
      if (rx == 1) {
        x = last - x;
        y = last - y;
      }
      std::swap(x, y);
    }
  }
  return d;
}

template <class T>
void permute(std::vector<T>& v, const std::vector<Index>& order, std::vector<T>& scratch) {
  if (v.size() != order.size()) return;  // (an array this model does not use: empty)
  scratch.resize(v.size());
  for (std::size_t k = 0; k < order.size(); ++k) scratch[k] = v[static_cast<std::size_t>(order[k])];
  std::copy(scratch.begin(), scratch.end(), v.begin());  // into the same storage
}

}  // namespace

double order_spread(const ParticleStore& p, const Box& box, double spacing) {
  const std::size_t n = p.size();
  if (n == 0) return 0;
  const auto [x0, x1] = extent(p, box, 0);
  const auto [y0, y1] = extent(p, box, 1);
  const double whole = (x1 - x0 + spacing) * (y1 - y0 + spacing);
  double sum = 0;
  for (std::size_t b = 0; b < block_count(n); ++b) {  // (in block order: the same sum on every rank)
    double lx = std::numeric_limits<double>::max(), hx = std::numeric_limits<double>::lowest();
    double ly = lx, hy = hx;
    for (std::size_t k = b * sum_block; k < std::min(n, (b + 1) * sum_block); ++k) {
      const double x = box.wrap(0, p.x[k]), y = box.wrap(1, p.y[k]);
      lx = std::min(lx, x); hx = std::max(hx, x);
      ly = std::min(ly, y); hy = std::max(hy, y);
    }
    sum += (hx - lx + spacing) * (hy - ly + spacing);
  }
  return sum / whole;
}

std::vector<Index> spatial_order(const ParticleStore& p, const Box& box, double spacing, SortOrder how,
                                 std::array<int, 2> grid) {
  const std::size_t n = p.size();
  if (!(spacing > 0)) throw std::invalid_argument("spatial_order: the cell width must be positive");
  if (how == SortOrder::grid && (grid[0] < 1 || grid[1] < 1 || grid[0] * grid[1] > 65536))
    throw std::invalid_argument("spatial_order: the grid must have 1 to 65536 tiles");
  std::array<double, 2> lo{}, width{};
  std::array<std::uint32_t, 2> cells{};
  for (int a = 0; a < 2; ++a) {
    const auto [l, h] = extent(p, box, a);
    // At most 2^24 cells a side (a particle flung far away coarsens the grid, not the key).
    const double c = std::clamp(std::floor((h - l) / spacing), 1.0, 16777216.0);
    cells[a] = static_cast<std::uint32_t>(c);
    lo[a] = l;
    width[a] = (h - l) / c;
    if (!(width[a] > 0)) width[a] = 1;
  }
  int bits = 1;
  while ((std::uint32_t{1} << bits) < std::max(cells[0], cells[1])) ++bits;
  // (rows along the shorter side, so that a range of them is a strip across the longer one; a
  // square box: along x, as the builders make them)
  const int long_axis = width[0] * cells[0] > width[1] * cells[1] ? 0 : 1;
  std::vector<std::pair<std::uint64_t, Index>> key(n);
  for (std::size_t k = 0; k < n; ++k) {
    std::uint32_t c[2];
    for (int a = 0; a < 2; ++a) {
      const double q = box.wrap(a, a == 0 ? p.x[k] : p.y[k]);
      const double f = std::floor((q - lo[a]) / width[a]);
      c[a] = static_cast<std::uint32_t>(std::clamp(f, 0.0, static_cast<double>(cells[a] - 1)));
    }
    std::uint64_t order_key;
    if (how == SortOrder::hilbert) {
      order_key = hilbert_index(c[0], c[1], bits);
    } else if (how == SortOrder::grid) {  // the tile (equal shares of the cells), then rows along x in it
      const std::uint64_t tx = static_cast<std::uint64_t>(c[0]) * static_cast<std::uint64_t>(grid[0]) / cells[0];
      const std::uint64_t ty = static_cast<std::uint64_t>(c[1]) * static_cast<std::uint64_t>(grid[1]) / cells[1];
      order_key = (ty * static_cast<std::uint64_t>(grid[0]) + tx) << 48 | static_cast<std::uint64_t>(c[1]) << 24 | c[0];
    } else {
      order_key = long_axis == 1 ? static_cast<std::uint64_t>(c[1]) << 32 | c[0]   // rows along x
                                 : static_cast<std::uint64_t>(c[0]) << 32 | c[1];  // columns along y
    }
    key[k] = {order_key, static_cast<Index>(k)};
  }
  std::sort(key.begin(), key.end());  // (the index breaks ties: the present order within a cell)
  std::vector<Index> order(n);
  for (std::size_t k = 0; k < n; ++k) order[k] = key[k].second;
  return order;
}

void check_order(const std::vector<Index>& order, std::size_t n) {
  std::vector<std::uint8_t> seen(n, 0);
  bool permutation = order.size() == n;
  for (std::size_t k = 0; k < order.size() && permutation; ++k) {
    const auto o = static_cast<std::size_t>(order[k]);
    permutation = order[k] >= 0 && o < n && !seen[o];
    if (permutation) seen[o] = 1;
  }
  if (!permutation)
    throw InputError(fmt::format("renumber: the order must list each of the {} particles' indices 0..{} once", n,
                                 static_cast<std::int64_t>(n) - 1));
}

std::vector<Index> renumber(Model& m, const std::vector<Index>& order) {
  ParticleStore& p = m.particles;
  const std::size_t n = p.size();
  check_order(order, n);
  std::vector<Index> new_of_old(n, -1);
  for (std::size_t k = 0; k < n; ++k) new_of_old[static_cast<std::size_t>(order[k])] = static_cast<Index>(k);
  {
    std::vector<double> d;
    for (auto* v : {&p.x, &p.y, &p.vx, &p.vy, &p.fx, &p.fy, &p.mass, &p.radius, &p.damping,
                    &p.heat, &p.omega, &p.theta, &p.torque, &p.inertia})
      permute(*v, order, d);
    std::vector<std::int32_t> i32;
    permute(p.gid, order, i32);
    permute(p.grain, order, i32);
    permute(p.broken_bonds, order, i32);
    std::vector<std::uint32_t> u32;
    permute(p.tags, order, u32);
    std::vector<std::int16_t> i16;
    permute(p.motion_group, order, i16);
  }
  for (std::size_t k = 0; k < n; ++k) p.index_of.set(p.gid[k], static_cast<Index>(k));

  // Bonds: ends renumbered, then sorted by them, so the bond pass walks the particles in order again.
  BondList& b = m.bonds;
  DemBonds& d = m.dem.bonds;
  const bool dem = m.dem.params.on && d.size() == b.size();
  const std::size_t nb = b.size();
  for (std::size_t q = 0; q < nb; ++q) {
    b.i[q] = new_of_old[static_cast<std::size_t>(b.i[q])];
    b.j[q] = new_of_old[static_cast<std::size_t>(b.j[q])];
    if (!dem && b.i[q] > b.j[q]) {  // (a DEM bond's state is oriented i -> j: it keeps its ends)
      std::swap(b.i[q], b.j[q]);
      if (b.alive(q)) b.image_x[q] = static_cast<std::int8_t>(-b.image_x[q]);
      b.image_y[q] = static_cast<std::int8_t>(-b.image_y[q]);
    }
  }
  std::vector<std::pair<std::uint64_t, std::uint32_t>> key(nb);
  for (std::size_t q = 0; q < nb; ++q) {
    const auto lo = static_cast<std::uint64_t>(std::min(b.i[q], b.j[q]));
    const auto hi = static_cast<std::uint64_t>(std::max(b.i[q], b.j[q]));
    key[q] = {lo << 32 | hi, static_cast<std::uint32_t>(q)};
  }
  std::sort(key.begin(), key.end());
  std::vector<Index> bond_order(nb);
  for (std::size_t q = 0; q < nb; ++q) bond_order[q] = static_cast<Index>(key[q].second);
  {
    std::vector<Index> ix;
    permute(b.i, bond_order, ix);
    permute(b.j, bond_order, ix);
    std::vector<std::int8_t> i8;
    permute(b.image_x, bond_order, i8);
    permute(b.image_y, bond_order, i8);
    std::vector<double> v;
    permute(b.r0, bond_order, v);
    permute(b.r_cut, bond_order, v);
    std::vector<std::uint16_t> u16;
    permute(b.k_class, bond_order, u16);
    if (dem)
      for (auto* a : {&d.ex0, &d.ey0, &d.arm_i, &d.arm_j, &d.width, &d.theta_i0, &d.theta_j0, &d.tensile, &d.shear})
        permute(*a, bond_order, v);
  }
  b.stamp = b.ends_stamp = new_stamp();

  for (Plate& g : m.plates) {
    for (Index& i : g.members) i = new_of_old[static_cast<std::size_t>(i)];
    std::sort(g.members.begin(), g.members.end());
  }
  return new_of_old;
}

}  // namespace lsm
