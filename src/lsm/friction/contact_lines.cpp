#include "lsm/friction/contact_lines.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>

namespace lsm {

void ContactLines::build(std::size_t n, const Index* i, const Index* j, const double* tx,
                         const double* ty, double straight, std::size_t min_length) {
  Index np = 0;
  for (std::size_t c = 0; c < n; ++c) np = std::max({np, i[c] + 1, j[c] + 1});
  auto ends = [&](std::size_t c) {
    return static_cast<std::uint64_t>(static_cast<std::uint32_t>(i[c])) << 32 |
           static_cast<std::uint32_t>(j[c]);
  };
  auto joins = [&](std::size_t c) { return i[c] >= 0; };  // i < 0: a wall
  // The same contacts, each tangent turned since the continuations were last decided by less
  // than they can tell apart (a cosine between two unit vectors moves by at most the sum of
  // their moves): every continuation stands, and with it every line.
  bool same_ends = built && last_ends.size() == n && straight == last_straight &&
                   min_length == last_min_length;
  for (std::size_t c = 0; same_ends && c < n; ++c) same_ends = last_ends[c] == ends(c);
  if (same_ends) {
    turned.assign(static_cast<std::size_t>(np), 0.0);
    for (std::size_t c = 0; c < n; ++c) {
      if (!joins(c)) continue;
      const double dx = tx[c] - decided_tx[c], dy = ty[c] - decided_ty[c];
      const double d = std::sqrt(dx * dx + dy * dy);
      turned[i[c]] = std::max(turned[i[c]], d);
      turned[j[c]] = std::max(turned[j[c]], d);
    }
    bool stand = true;
    for (Index p = 0; p < np && stand; ++p) stand = turned[p] + 1e-12 < margin[p];
    if (stand) return;
  }
  // The build's working arrays live for the build alone: kept between builds they held about 65
  // bytes a contact (bench_friction's packing: 215 bytes a particle) for allocations that the
  // build's cost dwarfs.
  std::vector<std::int32_t> first, members, other, best, link, stamp;
  std::vector<double> out_x, out_y;
  std::vector<std::uint8_t> seen;
  // Each particle's particle-pair contacts (counting sort), with the direction from the particle
  // to the other one: -e from j, +e from i, e = (ty, -tx).
  first.assign(static_cast<std::size_t>(np) + 1, 0);
  for (std::size_t c = 0; c < n; ++c)
    if (joins(c)) { ++first[i[c] + 1]; ++first[j[c] + 1]; }
  for (Index p = 0; p < np; ++p) first[p + 1] += first[p];
  const auto total = static_cast<std::size_t>(first[np]);
  members.resize(total);
  other.resize(total);
  out_x.resize(total);
  out_y.resize(total);
  stamp.assign(first.begin(), first.end() - 1);  // fill cursor per particle
  for (std::size_t c = 0; c < n; ++c)
    if (joins(c)) {
      const std::int32_t a = stamp[i[c]]++, b = stamp[j[c]]++;
      members[a] = members[b] = static_cast<std::int32_t>(c);
      other[a] = j[c]; other[b] = i[c];
      out_x[a] = ty[c]; out_y[a] = -tx[c];
      out_x[b] = -ty[c]; out_y[b] = tx[c];
    }
  auto far = [&](std::int32_t c, Index p) { return j[c] == p ? i[c] : j[c]; };
  auto side = [&](std::int32_t c, Index p) { return j[c] == p ? 1 : 0; };
  // The straightest continuation of each member at its particle (as a member slot, -1 for none).
  // margin[p]: how far p's tangents may turn before a continuation there could change: a
  // quarter of the gap between the two lowest cosines (each moves by up to twice the turn) and
  // half the gap to the threshold.
  best.assign(total, -1);
  margin.assign(static_cast<std::size_t>(np), std::numeric_limits<double>::infinity());
  for (Index p = 0; p < np; ++p)
    for (std::int32_t a = first[p]; a < first[p + 1]; ++a) {
      double lowest = -straight;
      double m1 = std::numeric_limits<double>::infinity(), m2 = m1;
      for (std::int32_t b = first[p]; b < first[p + 1]; ++b) {
        if (b == a || other[b] == other[a]) continue;  // same pair twice
        const double cosine = out_x[a] * out_x[b] + out_y[a] * out_y[b];
        if (cosine < lowest) { lowest = cosine; best[a] = b; }
        if (cosine < m1) { m2 = m1; m1 = cosine; }
        else if (cosine < m2) m2 = cosine;
      }
      const double room = best[a] >= 0 ? std::min(0.25 * (m2 - m1), 0.5 * (-straight - m1))
                                       : 0.5 * (m1 + straight);
      margin[p] = std::min(margin[p], room);
    }
  decided_tx.assign(tx, tx + n);
  decided_ty.assign(ty, ty + n);
  last_straight = straight;
  last_min_length = min_length;
  // link[2c + side]: the contact continuing c through its i (side 0) or j (side 1) particle.
  link.assign(2 * n, -1);
  for (Index p = 0; p < np; ++p)
    for (std::int32_t a = first[p]; a < first[p + 1]; ++a) {
      const std::int32_t b = best[a];
      if (b > a && best[b] == a) {
        const std::int32_t c = members[a], d = members[b];
        link[2 * c + side(c, p)] = d;
        link[2 * d + side(d, p)] = c;
      }
    }
  // The lines are a function of the links and the contacts' ends alone: when neither changed
  // since the last build (the same contacts, bent by less than decides a continuation), they
  // stand. The walk below chases the links across the contact order, a cache miss per step.
  if (same_ends && last_link.size() == link.size() &&
      std::equal(link.begin(), link.end(), last_link.begin()))
    return;
  last_link.assign(link.begin(), link.end());
  last_ends.resize(n);
  for (std::size_t c = 0; c < n; ++c) last_ends[c] = ends(c);
  built = true;
  start.clear();
  order.clear();
  through.clear();
  closed.clear();
  line_of.assign(n, -1);
  longest = 0;
  // Walk the links: open lines from their ends first, then the rings that remain.
  seen.assign(n, 0);
  stamp.assign(static_cast<std::size_t>(np), -1);
  std::int32_t walk_id = 0;
  auto walk = [&](std::int32_t c, int out) {
    const std::size_t begin = order.size();
    ++walk_id;
    order.push_back(c);
    seen[c] = 1;
    stamp[i[c]] = stamp[j[c]] = walk_id;
    bool ring = false;
    Index ring_p = 0;
    std::int32_t cur = c;
    for (;;) {
      const std::int32_t d = link[2 * cur + out];
      if (d < 0) break;
      const Index p = out == 1 ? j[cur] : i[cur];
      if (seen[d]) {
        if (d == c && order.size() - begin > 2) { ring = true; ring_p = p; }
        break;
      }
      const Index q = far(d, p);
      if (stamp[q] == walk_id) break;  // the line would meet itself: not a chain
      through.push_back(p);
      order.push_back(d);
      seen[d] = 1;
      stamp[q] = walk_id;
      out = 1 - side(d, p);
      cur = d;
    }
    through.push_back(ring ? ring_p : -1);
    const std::size_t length = order.size() - begin;
    if (length < min_length) {
      order.resize(begin);
      through.resize(begin);
      return;
    }
    for (std::size_t q = begin; q < order.size(); ++q) line_of[order[q]] = static_cast<std::int32_t>(closed.size());
    start.push_back(static_cast<std::int32_t>(begin));
    closed.push_back(ring ? 1 : 0);
    longest = std::max(longest, length);
  };
  for (std::size_t c = 0; c < n; ++c) {
    if (seen[c] || !joins(c)) continue;
    const bool has_i = link[2 * c] >= 0, has_j = link[2 * c + 1] >= 0;
    if (!has_i || !has_j) walk(static_cast<std::int32_t>(c), has_j ? 1 : 0);
  }
  for (std::size_t c = 0; c < n; ++c)
    if (!seen[c] && joins(c)) walk(static_cast<std::int32_t>(c), 1);
  start.push_back(static_cast<std::int32_t>(order.size()));
  make_groups(static_cast<std::size_t>(np), i, j);
}

void ContactLines::make_groups(std::size_t particles, const Index* i, const Index* j) {
  // Greedy in line order: each line takes the lowest group that none of its particles is in yet
  // (64 groups; a line finding none goes to a last class, solved in order on one thread).
  constexpr int most = 64;
  std::vector<std::uint64_t> in_groups(particles, 0);  // per particle: the groups of the lines through it
  std::vector<std::int32_t> group_of(count(), most);
  std::array<std::int32_t, most + 1> size{};
  for (std::size_t l = 0; l < count(); ++l) {
    std::uint64_t u = 0;
    for (std::int32_t q = start[l]; q < start[l + 1]; ++q) u |= in_groups[i[order[q]]] | in_groups[j[order[q]]];
    if (~u == 0) { ++size[most]; continue; }
    const int g = __builtin_ctzll(~u);
    const std::uint64_t bit = std::uint64_t{1} << g;
    for (std::int32_t q = start[l]; q < start[l + 1]; ++q) {
      in_groups[i[order[q]]] |= bit;
      in_groups[j[order[q]]] |= bit;
    }
    group_of[l] = g;
    ++size[g];
  }
  std::array<std::int32_t, most + 1> slot;
  slot.fill(-1);
  group_start.assign(1, 0);
  parallel_groups = 0;
  for (int g = 0; g <= most; ++g) {
    if (size[g] == 0) continue;
    slot[g] = group_start.back();
    group_start.push_back(group_start.back() + size[g]);
    if (g < most) ++parallel_groups;
  }
  group_lines.resize(count());
  for (std::size_t l = 0; l < count(); ++l) group_lines[slot[group_of[l]]++] = static_cast<std::int32_t>(l);
}

}  // namespace lsm
