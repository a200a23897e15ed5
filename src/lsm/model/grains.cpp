#include "lsm/model/grains.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <queue>
#include <set>
#include <tuple>

#include "lsm/core/random.hpp"

namespace lsm {

std::vector<double> grain_size_cdf(const GrainConfig& g) {
  const std::int64_t n = g.max_size - g.min_size + 1;
  std::vector<double> w(static_cast<std::size_t>(n));
  const double mu = std::log(g.median);
  auto normal_cdf = [&](double s) { return 0.5 * std::erfc(-(std::log(s) - mu) / (g.sigma * std::numbers::sqrt2)); };
  for (std::int64_t q = 0; q < n; ++q) {
    const double s = static_cast<double>(g.min_size + q);
    switch (g.distribution) {
      case GrainSizeLaw::uniform: w[q] = 1.0; break;
      case GrainSizeLaw::powerlaw: w[q] = std::pow(s, -g.exponent); break;
      case GrainSizeLaw::lognormal: w[q] = normal_cdf(s + 0.5) - normal_cdf(std::max(s - 0.5, 1e-300)); break;
    }
  }
  double total = 0;
  for (double x : w) total += x;
  if (!(total > 0)) {  // a log-normal far outside [min, max]: its tail, by the nearest end
    std::fill(w.begin(), w.end(), 0.0);
    w[g.median > static_cast<double>(g.max_size) ? w.size() - 1 : 0] = total = 1.0;
  }
  double run = 0;
  for (double& x : w) x = (run += x) / total;
  w.back() = 1.0;
  return w;
}

namespace {

// The bonds between eligible particles as a neighbour list, with the vector from i to j.
struct Adjacency {
  std::vector<std::size_t> start;
  std::vector<Index> other;
  std::vector<double> dx, dy;

  Adjacency(const Model& m, const std::vector<char>& eligible) {
    const ParticleStore& p = m.particles;
    const BondList& b = m.bonds;
    std::vector<std::size_t> count(p.size() + 1, 0);
    for (std::size_t q = 0; q < b.size(); ++q)
      if (eligible[b.i[q]] && eligible[b.j[q]]) ++count[b.i[q] + 1], ++count[b.j[q] + 1];
    for (std::size_t k = 0; k < p.size(); ++k) count[k + 1] += count[k];
    start = count;
    other.resize(start.back());
    dx.resize(start.back());
    dy.resize(start.back());
    for (std::size_t q = 0; q < b.size(); ++q) {
      const Index i = b.i[q], j = b.j[q];
      if (!eligible[i] || !eligible[j]) continue;
      const double ex = p.x[j] - p.x[i] + b.image_x[q] * m.box.length[0];
      const double ey = p.y[j] - p.y[i] + b.image_y[q] * m.box.length[1];
      std::size_t& a = count[i];
      other[a] = j, dx[a] = ex, dy[a] = ey, ++a;
      std::size_t& c = count[j];
      other[c] = i, dx[c] = -ex, dy[c] = -ey, ++c;
    }
  }
};

constexpr std::int32_t unassigned = -2;  // an eligible particle not yet in a grain

}  // namespace

GrainStats make_grains(Model& m, const std::vector<char>& eligible, const GrainConfig& g,
                       std::uint64_t seed, std::int32_t first_id) {
  ParticleStore& p = m.particles;
  const std::size_t n = p.size();
  const Adjacency adj(m, eligible);
  GrainStats stats;
  std::vector<std::int32_t> free_count(n, 0);  // unassigned eligible neighbours
  std::vector<double> order_key(n, 0);
  using SeedEntry = std::tuple<std::int32_t, double, Index>;  // fewest free neighbours first
  std::priority_queue<SeedEntry, std::vector<SeedEntry>, std::greater<>> seeds;
  for (std::size_t k = 0; k < n; ++k) {
    if (!eligible[k]) continue;
    p.grain[k] = unassigned;
    free_count[k] = static_cast<std::int32_t>(adj.start[k + 1] - adj.start[k]);
    order_key[k] = uniform_open(seed, RandomStream::grain_order, static_cast<std::uint64_t>(p.gid[k]));
    seeds.emplace(free_count[k], order_key[k], static_cast<Index>(k));
  }

  std::int32_t max_free = 0;
  for (std::size_t k = 0; k < n; ++k) max_free = std::max(max_free, free_count[k]);
  // A neighbour already taken (or outside) counts as this much distance less: grains fill the
  // crevices next to them first, which leaves few pockets (a quarter as many as without).
  double spacing = 0;
  for (std::size_t a = 0; a < adj.other.size(); ++a) spacing += std::hypot(adj.dx[a], adj.dy[a]);
  const double fill_weight = 3.0 * (adj.other.empty() ? 1.0 : spacing / static_cast<double>(adj.other.size()));
  const std::vector<double> cdf = grain_size_cdf(g);
  std::uint64_t draws = 0;
  auto draw = [&] {
    const double u = uniform_open(seed, RandomStream::grain_size, draws++);
    return g.min_size + static_cast<std::int64_t>(std::lower_bound(cdf.begin(), cdf.end(), u) - cdf.begin());
  };
  std::multiset<std::int64_t> pending;  // sizes drawn and not yet placed

  // Growth scratch: the particles in the order the grain would take them.
  std::vector<std::uint32_t> visited(n, 0);
  std::uint32_t stamp = 0;
  std::vector<double> ox(n, 0), oy(n, 0);  // offset from the seed along the bonds
  std::vector<Index> order;
  using Front = std::pair<double, Index>;
  std::vector<std::int64_t> sizes;  // by grain - first_id

  auto grow = [&](Index s, std::int64_t target, std::uint64_t grain_key) {
    const double aspect = 1.0 + (g.aspect_max - 1.0) * uniform_open(seed, RandomStream::grain_shape, 3 * grain_key);
    const double angle = std::numbers::pi * uniform_open(seed, RandomStream::grain_shape, 3 * grain_key + 1);
    const double ca = std::cos(angle), sa = std::sin(angle);
    const std::uint64_t rough_key = static_cast<std::uint64_t>(uniform_open(seed, RandomStream::grain_shape, 3 * grain_key + 2) * 0x1p62);
    auto distance = [&](Index k) {  // elliptical, of area-preserving aspect, with rough edges
      const double u = ca * ox[k] + sa * oy[k], v = -sa * ox[k] + ca * oy[k];
      const double rough = uniform_open(rough_key, RandomStream::grain_shape, static_cast<std::uint64_t>(p.gid[k]));
      return std::sqrt(u * u / aspect + v * v * aspect) * (0.8 + 0.4 * rough);
    };
    ++stamp;
    order.clear();
    std::priority_queue<Front, std::vector<Front>, std::greater<>> front;
    ox[s] = oy[s] = 0;
    visited[s] = stamp;
    front.emplace(0.0, s);
    while (!front.empty() && static_cast<std::int64_t>(order.size()) < target) {
      const Index k = front.top().second;
      front.pop();
      order.push_back(k);
      for (std::size_t a = adj.start[k]; a < adj.start[k + 1]; ++a) {
        const Index j = adj.other[a];
        if (visited[j] == stamp || p.grain[j] != unassigned) continue;
        visited[j] = stamp;
        ox[j] = ox[k] + adj.dx[a];
        oy[j] = oy[k] + adj.dy[a];
        front.emplace(distance(j) - fill_weight * static_cast<double>(max_free - free_count[j]), j);
      }
    }
  };
  auto commit = [&](std::size_t count, std::int32_t id) {
    for (std::size_t q = 0; q < count; ++q) {
      const Index k = order[q];
      p.grain[k] = id;
      for (std::size_t a = adj.start[k]; a < adj.start[k + 1]; ++a) {
        const Index j = adj.other[a];
        if (p.grain[j] != unassigned) continue;
        --free_count[j];
        seeds.emplace(free_count[j], order_key[j], j);
      }
    }
  };

  while (!seeds.empty()) {
    const auto [free, key, s] = seeds.top();
    seeds.pop();
    if (p.grain[s] != unassigned || free != free_count[s]) continue;  // taken, or a stale entry
    const auto id = static_cast<std::int32_t>(first_id + sizes.size());
    std::int64_t target = 0;
    if (pending.empty()) {
      target = draw();
    } else {
      const auto largest = std::prev(pending.end());
      target = *largest;
      pending.erase(largest);
    }
    grow(s, target, static_cast<std::uint64_t>(sizes.size()));
    const auto pocket = static_cast<std::int64_t>(order.size());
    if (pocket < target) {  // the seed's free pocket is all of `order`
      ++stats.short_pockets;
      pending.insert(target);
      auto fits = pending.upper_bound(pocket);
      if (pocket >= g.min_size && fits != pending.begin()) {
        target = *--fits;  // a size drawn earlier that fits; the rest of the pocket waits
        pending.erase(fits);
      } else {
        // No size drawn so far fits: the pocket joins the smallest grain it touches.
        std::int32_t best = -1;
        for (const Index k : order)
          for (std::size_t a = adj.start[k]; a < adj.start[k + 1]; ++a) {
            const std::int32_t h = p.grain[adj.other[a]];
            if (h < first_id) continue;
            if (best < 0 || sizes[h - first_id] < sizes[best - first_id] ||
                (sizes[h - first_id] == sizes[best - first_id] && h < best))
              best = h;
          }
        if (best >= 0) {
          commit(order.size(), best);
          sizes[best - first_id] += pocket;
          stats.merged += pocket;
          continue;
        }
        target = pocket;  // an island of its own
      }
    }
    commit(static_cast<std::size_t>(std::min(target, pocket)), id);
    sizes.push_back(std::min(target, pocket));
  }
  stats.grains = static_cast<std::int32_t>(sizes.size());
  stats.unplaced = static_cast<std::int64_t>(pending.size());
  return stats;
}

std::int64_t set_grain_bonds(Model& m, const GrainConfig& g, double bond_k, double bond_eps_c,
                             const BondStrength& strength) {
  const ParticleStore& p = m.particles;
  BondList& b = m.bonds;
  BondList kept;
  std::int64_t removed = 0;
  for (std::size_t q = 0; q < b.size(); ++q) {
    const std::int32_t gi = p.grain[b.i[q]], gj = p.grain[b.j[q]];
    double k = b.k(q), cut = b.r_cut[q];
    if (gi >= 0 || gj >= 0) {
      const bool inside = gi == gj;
      if (!inside && !g.bonded_between) {
        ++removed;
        continue;
      }
      k = inside ? g.intra_k.value_or(bond_k) : g.inter_k.value_or(bond_k);
      const double mean = inside ? g.intra_eps_c.value_or(unbreakable) : g.inter_eps_c.value_or(bond_eps_c);
      const double eps = strength(p.gid[b.i[q]], p.gid[b.j[q]], mean);
      cut = std::isfinite(eps) ? b.r0[q] * (1.0 + eps) : unbreakable;
    }
    kept.add(b.i[q], b.j[q], b.image_x[q], b.image_y[q], b.r0[q], k, cut);
  }
  b = std::move(kept);
  return removed;
}

}  // namespace lsm
