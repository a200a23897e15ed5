#include "lsm/friction/friction_share.hpp"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>
#include <limits>
#include <stdexcept>

#include <fmt/format.h>

#include "lsm/core/clock.hpp"
#include "lsm/core/threads.hpp"
#include "lsm/friction/friction_solve.hpp"

namespace lsm {

namespace {
// A collective's byte count or offset (an int in MPI): the gathers of a model whose contacts or
// particles exceed 2 GB in all stop with a clear line instead of wrapping around.
int count_of(std::size_t bytes) {
  if (bytes > static_cast<std::size_t>(std::numeric_limits<int>::max()))
    throw std::length_error("the friction solve shared by MPI ranks gathers at most 2 GB (contacts or particles): too large a model");
  return static_cast<int>(bytes);
}
}  // namespace

FrictionShare::FrictionShare(int rank, int ranks, std::vector<int> block_owner)
    : rank_(rank), ranks_(ranks), block_owner_(std::move(block_owner)) {
  if (ranks_ > 64) throw std::logic_error("FrictionShare: at most 64 ranks (a particle's mask is 64 bits)");
  const auto first = std::find(block_owner_.begin(), block_owner_.end(), rank_);
  const auto last = std::find_if(first, block_owner_.end(), [&](int r) { return r != rank_; });
  first_ = static_cast<Index>((first - block_owner_.begin()) * static_cast<std::ptrdiff_t>(sum_block));
  last_ = static_cast<Index>((last - block_owner_.begin()) * static_cast<std::ptrdiff_t>(sum_block));
  links_.resize(static_cast<std::size_t>(ranks_ - 1));
  for (int s = 0, q = 0; s < ranks_; ++s)
    if (s != rank_) links_[static_cast<std::size_t>(q++)].rank = s;
  counts_.resize(static_cast<std::size_t>(ranks_));
  displs_.resize(static_cast<std::size_t>(ranks_));
}

// Tiles go to the rank owning the middle contact's particle j (the contacts follow the particle
// order, so a rank solves the contacts of about its own strip); a seam group between tiles b and
// b + 1 to tile b's rank, the last phase's group to tile 0's. A particle's body is needed by the
// ranks solving its contacts, owning their tiles (which sum their heat and work), and owning it.
bool FrictionShare::plan(const ContactSchedule& S, const Index* ci, const Index* cj, std::size_t np,
                         std::size_t replicate_at_most) {
  // (the mode is chosen with the contacts alone: the kicks on the same contacts, which hand their
  // working copies and carry on, keep it)
  if (planned_ && S.version == version_) return false;
  const double t_plan = wall_seconds();
  planned_ = true;
  version_ = S.version;
  replicated_ = S.n <= replicate_at_most;
  // The ranks' contacts and mode agree, or the run stops with one line: a rank planning other
  // contacts would wait for messages that never come (a hang, not an error).
  std::uint64_t print = 14695981039346656037ull ^ S.n ^ (replicated_ ? std::uint64_t{1} << 63 : 0);
  for (std::size_t k = 0; k < S.n; ++k)
    print = (print ^ (static_cast<std::uint64_t>(static_cast<std::uint32_t>(ci[k])) << 32 |
                      static_cast<std::uint32_t>(cj[k]))) * 1099511628211ull;
  if (!same_on_all_ranks(print))
    throw std::runtime_error(fmt::format("the ranks disagree on the friction solve's contacts ({} on rank {}): "
                                         "stopping rather than waiting on each other", S.n, rank_));
  if (replicated_) {
    plan_replicated(S, ci, cj, np);
    seconds_plan += wall_seconds() - t_plan;
    ++plans;
    ++plans_replicated;
    return true;
  }
  const std::size_t n = S.n, T = S.tiles(), tile = S.tile;
  n_ = n;
  const auto me = static_cast<std::int16_t>(rank_);
  auto bo = [&](Index p) { return block_owner_[static_cast<std::size_t>(p) / sum_block]; };
  auto bit = [](int r) { return std::uint64_t{1} << r; };
  std::vector<int> tile_owner(T);
  for (std::size_t t = 0; t < T; ++t) {
    const std::size_t k0 = t * tile, k1 = std::min(n, k0 + tile);
    tile_owner[t] = bo(cj[(k0 + k1 - 1) / 2]);
  }
  const std::size_t groups = S.group_start.size() - 1;
  const auto even = static_cast<std::size_t>(S.phase_start[1]), rest = static_cast<std::size_t>(S.phase_start[2]);
  std::vector<int> group_owner(groups, T > 0 ? tile_owner[0] : 0);
  for (std::size_t g = 0; g < groups && g < rest; ++g) group_owner[g] = tile_owner[g < even ? 2 * g : 2 * (g - even) + 1];
  owner_.resize(n);
  for (std::size_t k = 0; k < n; ++k) owner_[k] = static_cast<std::int16_t>(tile_owner[k / tile]);
  for (std::size_t g = 0; g < groups; ++g)
    for (std::int32_t q = S.group_start[g]; q < S.group_start[g + 1]; ++q)
      owner_[static_cast<std::size_t>(S.seam_order[q])] = static_cast<std::int16_t>(group_owner[g]);
  tile_mine.assign(T, 0);
  for (std::size_t t = 0; t < T; ++t) tile_mine[t] = tile_owner[t] == rank_;
  group_mine.assign(groups, 0);
  for (std::size_t g = 0; g < groups; ++g) group_mine[g] = group_owner[g] == rank_;
  mask_.resize(np);
  for (std::size_t p = 0; p < np; ++p) mask_[p] = bit(bo(static_cast<Index>(p)));
  own_count_.assign(static_cast<std::size_t>(ranks_), 0);
  for (std::size_t k = 0; k < n; ++k) {
    const std::uint64_t b = bit(owner_[k]) | bit(tile_owner[k / tile]);
    mask_[static_cast<std::size_t>(cj[k])] |= b;
    if (ci[k] != no_particle) mask_[static_cast<std::size_t>(ci[k])] |= b;
    ++own_count_[static_cast<std::size_t>(owner_[k])];
  }
  range_start.assign(T + 1, 0);
  ranges.clear();
  for (std::size_t t = 0; t < T; ++t) {
    const std::size_t k0 = t * tile, k1 = std::min(n, k0 + tile);
    const std::size_t before = ranges.size();
    for (std::size_t k = k0; k < k1; ++k) {
      if (owner_[k] != me) continue;
      const auto kk = static_cast<std::int32_t>(k);
      if (ranges.size() > before && ranges.back().second == kk) ++ranges.back().second;
      else ranges.emplace_back(kk, kk + 1);
    }
    range_start[t + 1] = static_cast<std::int32_t>(ranges.size());
  }
  auto link = [&](int s) -> Link& { return links_[static_cast<std::size_t>(s < rank_ ? s : s - 1)]; };
  for (Link& L : links_) {
    for (auto& v : L.send) v.clear();
    for (auto& v : L.recv) v.clear();
    L.res_send.clear();
    L.res_recv.clear();
  }
  // Phase by phase, in the order the sweeps visit: each particle changed in the phase (by the one
  // rank whose contacts there touch it) goes to the others of its mask, in order of first visit.
  std::vector<std::int8_t> listed(np, -1);  // per particle: the last phase that listed it
  auto visit = [&](std::size_t k, int o, int ph) {
    for (Index p : {ci[k], cj[k]}) {
      if (p == no_particle) continue;
      const auto q = static_cast<std::size_t>(p);
      if (listed[q] == ph) continue;
      listed[q] = static_cast<std::int8_t>(ph);
      std::uint64_t m = mask_[q] & ~bit(o);
      if (o != rank_ && (m & bit(rank_)) == 0) continue;
      for (; m != 0; m &= m - 1) {
        const int s = std::countr_zero(m);
        if (o == rank_) link(s).send[ph].push_back(p);
        else if (s == rank_) link(o).recv[ph].push_back(p);
      }
    }
  };
  for (std::size_t t = 0; t < T; ++t) {
    const std::size_t k0 = t * tile, k1 = std::min(n, k0 + tile);
    for (std::size_t k = k0; k < k1; ++k)
      if (!S.seam[k]) visit(k, tile_owner[t], 0);
  }
  for (int ph = 0; ph < 3; ++ph) {
    for (auto g = static_cast<std::size_t>(S.phase_start[ph]); g < static_cast<std::size_t>(S.phase_start[ph + 1]); ++g)
      for (std::int32_t q = S.group_start[g]; q < S.group_start[g + 1]; ++q)
        visit(static_cast<std::size_t>(S.seam_order[q]), group_owner[g], ph + 1);
  }
  heat_contacts.clear();
  heat_start.assign(T + 1, 0);
  for (std::size_t k = 0; k < n; ++k) {
    const int o = owner_[k];
    const Index a = ci[k], b = cj[k];
    const int t1 = tile_owner[k / tile], t2 = bo(b), t3 = a != no_particle ? bo(a) : t2;
    std::uint64_t m = (bit(t1) | bit(t2) | bit(t3)) & ~bit(o);
    for (; m != 0; m &= m - 1) {
      const int s = std::countr_zero(m);
      if (o == rank_) link(s).res_send.push_back(static_cast<std::int32_t>(k));
      else if (s == rank_) link(o).res_recv.push_back(static_cast<std::int32_t>(k));
    }
    if (!tile_mine[k / tile] && (owns(b) || (a != no_particle && owns(a))))
      heat_contacts.push_back(static_cast<std::int32_t>(k));
    heat_start[k / tile + 1] = static_cast<std::int32_t>(heat_contacts.size());
  }
  list_needed(np);
  seconds_plan += wall_seconds() - t_plan;
  ++plans;
  return true;
}

// Every rank solves every contact, in the serial order, and keeps each contact's results and
// memory (each is its "owner"); a contact's particles are needed by every rank.
void FrictionShare::plan_replicated(const ContactSchedule& S, const Index* ci, const Index* cj, std::size_t np) {
  const std::size_t n = S.n, T = S.tiles(), tile = S.tile;
  n_ = n;
  owner_.assign(n, static_cast<std::int16_t>(rank_));
  tile_mine.assign(T, 1);
  group_mine.assign(S.group_start.size() - 1, 1);
  own_count_.assign(static_cast<std::size_t>(ranks_), 0);
  own_count_[static_cast<std::size_t>(rank_)] = n;
  range_start.assign(T + 1, 0);
  ranges.clear();
  for (std::size_t t = 0; t < T; ++t) {
    ranges.emplace_back(static_cast<std::int32_t>(t * tile), static_cast<std::int32_t>(std::min(n, (t + 1) * tile)));
    range_start[t + 1] = static_cast<std::int32_t>(ranges.size());
  }
  for (Link& L : links_) {
    for (auto& v : L.send) v.clear();
    for (auto& v : L.recv) v.clear();
    L.res_send.clear();
    L.res_recv.clear();
  }
  const std::uint64_t all = ranks_ == 64 ? ~std::uint64_t{0} : (std::uint64_t{1} << ranks_) - 1;
  mask_.assign(np, 0);
  heat_contacts.clear();  // (every tile its own)
  heat_start.assign(T + 1, 0);
  for (std::size_t k = 0; k < n; ++k) {
    const Index a = ci[k], b = cj[k];
    mask_[static_cast<std::size_t>(b)] = all;
    if (a != no_particle) mask_[static_cast<std::size_t>(a)] = all;
  }
  list_needed(np);
}

// From the masks: the particles this rank needs from their owners, and those others need from it.
void FrictionShare::list_needed(std::size_t np) {
  auto bit = [](int r) { return std::uint64_t{1} << r; };
  auto bo = [&](Index p) { return block_owner_[static_cast<std::size_t>(p) / sum_block]; };
  auto link = [&](int s) -> Link& { return links_[static_cast<std::size_t>(s < rank_ ? s : s - 1)]; };
  needed_.clear();
  for (Link& L : links_) {
    L.need_send.clear();
    L.need_recv.clear();
  }
  for (std::size_t p = 0; p < np; ++p) {
    const auto q = static_cast<Index>(p);
    if (owns(q)) {
      for (std::uint64_t m = mask_[p] & ~bit(rank_); m != 0; m &= m - 1) link(std::countr_zero(m)).need_send.push_back(q);
    } else if ((mask_[p] & bit(rank_)) != 0) {
      needed_.push_back(q);
      link(bo(q)).need_recv.push_back(q);
    }
  }
}

void FrictionShare::exchange_needed(double* const* arrays, int count) {
  const auto m = static_cast<std::size_t>(count);
  for (Link& L : links_) {
    L.send_buf.resize(m * L.need_send.size());
    for (std::size_t q = 0; q < L.need_send.size(); ++q)
      for (std::size_t a = 0; a < m; ++a) L.send_buf[m * q + a] = arrays[a][L.need_send[q]];
    L.recv_buf.resize(m * L.need_recv.size());
  }
  swap(links_, 5);
  for (Link& L : links_)
    for (std::size_t q = 0; q < L.need_recv.size(); ++q)
      for (std::size_t a = 0; a < m; ++a) arrays[a][L.need_recv[q]] = L.recv_buf[m * q + a];
}

void FrictionShare::after_phase(int ph, BodyHot* body) {
  for (Link& L : links_) {
    const auto& s = L.send[ph];
    L.send_buf.resize(3 * s.size());
    for (std::size_t q = 0; q < s.size(); ++q) {
      const BodyHot& B = body[s[q]];
      L.send_buf[3 * q] = B.vx;
      L.send_buf[3 * q + 1] = B.vy;
      L.send_buf[3 * q + 2] = B.moved;
    }
    L.recv_buf.resize(3 * L.recv[ph].size());
  }
  swap(links_, ph);
  for (Link& L : links_) {
    const auto& r = L.recv[ph];
    for (std::size_t q = 0; q < r.size(); ++q) {
      BodyHot& B = body[r[q]];
      B.vx = L.recv_buf[3 * q];
      B.vy = L.recv_buf[3 * q + 1];
      B.moved = L.recv_buf[3 * q + 2];
    }
  }
}

template <class Pack, class Unpack>
void FrictionShare::gather_contacts(std::size_t n, std::size_t bytes, Pack&& pack, Unpack&& unpack) {
  if (n == 0 || replicated_) return;  // (no contacts: maybe no plan either; replicated: all here)
  if (n != owner_.size()) throw std::logic_error("FrictionShare: contacts other than those planned");
  const double t0 = wall_seconds();
  std::size_t total = 0;
  for (int r = 0; r < ranks_; ++r) {
    counts_[r] = count_of(own_count_[static_cast<std::size_t>(r)] * bytes);
    displs_[r] = count_of(total);
    total += own_count_[static_cast<std::size_t>(r)] * bytes;
  }
  count_of(total);
  mine_.resize(own_count_[static_cast<std::size_t>(rank_)] * bytes);
  unsigned char* out = mine_.data();
  for (std::size_t k = 0; k < n; ++k)
    if (owner_[k] == rank_) {
      pack(k, out);
      out += bytes;
    }
  all_.resize(total);
  allgather(mine_.data(), counts_[rank_], all_.data(), counts_, displs_, false);
  std::vector<std::size_t> at(displs_.begin(), displs_.end());
  for (std::size_t k = 0; k < n; ++k) {
    const auto o = static_cast<std::size_t>(owner_[k]);
    if (owner_[k] == rank_) continue;
    unpack(k, all_.data() + at[o]);
    at[o] += bytes;
  }
  seconds_gather += wall_seconds() - t0;
}

// In place: each rank's owned range of `bytes`-sized items (particles) to every rank.
void FrictionShare::gather_particles(void* data, std::size_t bytes, std::size_t np) {
  std::size_t r0 = 0;
  for (int r = 0; r < ranks_; ++r) {
    std::size_t r1 = r0;
    while (r1 < block_owner_.size() && block_owner_[r1] == r) ++r1;
    const std::size_t a = std::min(np, r0 * sum_block), b = std::min(np, r1 * sum_block);
    counts_[r] = count_of((b - a) * bytes);
    displs_[r] = count_of(a * bytes);
    r0 = r1;
  }
  allgather(nullptr, 0, data, counts_, displs_, true);
}

void FrictionShare::whole(FrictionContacts& c, BodyHot* body, std::size_t np, std::uint8_t* dirty,
                          std::size_t lines) {
  constexpr std::size_t bytes = sizeof(ContactHot) + 3 * sizeof(double);
  ContactHot* hot = c.scratch_hot.data();
  double* dyn = c.scratch_dyn.data();
  double* ust = c.u_start.data();
  double* force = c.force.data();
  gather_contacts(
      n_, bytes,
      [&](std::size_t k, unsigned char* o) {
        std::memcpy(o, hot + k, sizeof(ContactHot));
        std::memcpy(o + sizeof(ContactHot), dyn + k, 8);
        std::memcpy(o + sizeof(ContactHot) + 8, ust + k, 8);
        std::memcpy(o + sizeof(ContactHot) + 16, force + k, 8);
      },
      [&](std::size_t k, const unsigned char* o) {
        std::memcpy(hot + k, o, sizeof(ContactHot));
        std::memcpy(dyn + k, o + sizeof(ContactHot), 8);
        std::memcpy(ust + k, o + sizeof(ContactHot) + 8, 8);
        std::memcpy(force + k, o + sizeof(ContactHot) + 16, 8);
      });
  for (std::size_t k = 0; k < n_; ++k) {  // (the line build and the exact solve read them)
    c.tx[k] = hot[k].tx;
    c.ty[k] = hot[k].ty;
  }
  gather_particles(body, sizeof(BodyHot), np);
  if (dirty) or_bytes(dirty, static_cast<int>(lines));
}

void FrictionShare::send_results(FrictionContacts& c) {
  for (Link& L : links_) {
    L.send_buf.resize(2 * L.res_send.size());
    for (std::size_t q = 0; q < L.res_send.size(); ++q) {
      const auto k = static_cast<std::size_t>(L.res_send[q]);
      L.send_buf[2 * q] = c.heat[k];
      L.send_buf[2 * q + 1] = c.force[k];
    }
    L.recv_buf.resize(2 * L.res_recv.size());
  }
  swap(links_, 4);
  for (Link& L : links_)
    for (std::size_t q = 0; q < L.res_recv.size(); ++q) {
      const auto k = static_cast<std::size_t>(L.res_recv[q]);
      c.heat[k] = L.recv_buf[2 * q];
      c.force[k] = L.recv_buf[2 * q + 1];
    }
}

// Everyone's requests (keys), then everyone's answers (key, force, next_prior) to everyone; each
// rank takes the first answer to each of its requests.
void FrictionShare::exchange_memory(const std::vector<std::int64_t>& want,
                                    const std::function<bool(std::int64_t, double&, std::int8_t&)>& have,
                                    const std::function<void(std::int64_t, double, std::int8_t)>& take) {
  std::vector<int> counts(static_cast<std::size_t>(ranks_)), displs(static_cast<std::size_t>(ranks_));
  auto gather = [&](const void* mine, std::size_t bytes, std::vector<unsigned char>& all) {
    std::vector<double> s(static_cast<std::size_t>(ranks_), 0.0);
    s[static_cast<std::size_t>(rank_)] = static_cast<double>(bytes);
    sum(s.data(), ranks_);
    int total = 0;
    for (int r = 0; r < ranks_; ++r) {
      counts[r] = static_cast<int>(s[static_cast<std::size_t>(r)]);
      displs[r] = total;
      total += counts[r];
    }
    all.resize(static_cast<std::size_t>(total) + 1);
    allgather(mine, static_cast<int>(bytes), all.data(), counts, displs, false);
    return total;
  };
  std::vector<unsigned char> requests, answers, answers_all;
  const int asked = gather(want.data(), want.size() * sizeof(std::int64_t), requests);
  if (asked == 0) return;
  constexpr std::size_t size = 8 + 8 + 1;
  for (int q = 0; q < asked / 8; ++q) {
    std::int64_t key;
    std::memcpy(&key, requests.data() + 8 * q, 8);
    double f;
    std::int8_t prior;
    if (!have(key, f, prior)) continue;
    unsigned char a[size];
    std::memcpy(a, &key, 8);
    std::memcpy(a + 8, &f, 8);
    std::memcpy(a + 16, &prior, 1);
    answers.insert(answers.end(), a, a + size);
  }
  const int got = gather(answers.data(), answers.size(), answers_all);
  for (int q = 0; q < got / static_cast<int>(size); ++q) {
    const unsigned char* a = answers_all.data() + size * static_cast<std::size_t>(q);
    std::int64_t key;
    double f;
    std::int8_t prior;
    std::memcpy(&key, a, 8);
    std::memcpy(&f, a + 8, 8);
    std::memcpy(&prior, a + 16, 1);
    take(key, f, prior);
  }
}

void FrictionShare::fetch_memory(FrictionContacts& c) {
  const double t0 = wall_seconds();
  std::vector<std::int64_t> want;
  for (const auto& [k0, k1] : ranges)
    for (std::int32_t k = k0; k < k1; ++k)
      if (std::isnan(c.force[static_cast<std::size_t>(k)])) want.push_back(k);
  exchange_memory(
      want,
      [&](std::int64_t k, double& f, std::int8_t& prior) {
        f = c.force[static_cast<std::size_t>(k)];
        prior = c.next_prior[static_cast<std::size_t>(k)];
        return !std::isnan(f);
      },
      [&](std::int64_t k, double f, std::int8_t prior) {
        const auto kk = static_cast<std::size_t>(k);
        if (owner_[kk] != rank_ || !std::isnan(c.force[kk])) return;
        c.force[kk] = f;
        c.next_prior[kk] = prior;
      });
  // (a memory no rank holds is a NaN a solve made: kept, as the serial run keeps it)
  seconds_gather += wall_seconds() - t0;
}

void FrictionShare::gather_results(FrictionContacts& c, double* particle_heat, std::size_t np) {
  constexpr std::size_t bytes = 4 * sizeof(double) + 3;
  gather_contacts(
      c.size(), bytes,
      [&](std::size_t k, unsigned char* o) {
        std::memcpy(o, &c.u_start[k], 8);
        std::memcpy(o + 8, &c.force[k], 8);
        std::memcpy(o + 16, &c.heat[k], 8);
        std::memcpy(o + 24, &c.u_end[k], 8);
        std::memcpy(o + 32, &c.prior[k], 1);
        std::memcpy(o + 33, &c.state[k], 1);
        std::memcpy(o + 34, &c.next_prior[k], 1);
      },
      [&](std::size_t k, const unsigned char* o) {
        std::memcpy(&c.u_start[k], o, 8);
        std::memcpy(&c.force[k], o + 8, 8);
        std::memcpy(&c.heat[k], o + 16, 8);
        std::memcpy(&c.u_end[k], o + 24, 8);
        std::memcpy(&c.prior[k], o + 32, 1);
        std::memcpy(&c.state[k], o + 33, 1);
        std::memcpy(&c.next_prior[k], o + 34, 1);
      });
  gather_particles(particle_heat, sizeof(double), np);
  if (c.carry_kept) gather_particles(c.scratch_carry.data(), sizeof(FrictionContacts::Carry), np);
}

}  // namespace lsm
