// The friction solve's visiting order (ContactSchedule): what may run at once shares no particle,
// every contact is visited once a sweep, and a solve gives the same bits on any thread count.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstring>
#include <memory>
#include <random>
#include <set>

#include "lsm/core/threads.hpp"
#include "lsm/friction/contact_schedule.hpp"
#include "lsm/friction/friction_share.hpp"
#include "lsm/friction/friction_solve.hpp"

namespace lsm {
namespace {

// Contacts of a triangular packing nx x ny (6 neighbours each, rows in order: spatially sorted
// as the pair list is) plus a bottom wall under the first row; tangents of the bond directions.
struct Packing {
  std::vector<Index> i, j;
  std::vector<double> tx, ty;
  std::size_t particles = 0;
};

Packing triangular(int nx, int ny) {
  Packing p;
  p.particles = static_cast<std::size_t>(nx * ny);
  auto id = [&](int x, int y) { return static_cast<Index>(y * nx + ((x % nx) + nx) % nx); };
  for (int y = 0; y < ny; ++y)
    for (int x = 0; x < nx; ++x) {
      const Index a = id(x, y);
      if (y == 0) { p.i.push_back(no_particle); p.j.push_back(a); p.tx.push_back(1); p.ty.push_back(0); }
      auto add = [&](Index b, double ex, double ey) {
        p.i.push_back(a); p.j.push_back(b); p.tx.push_back(-ey); p.ty.push_back(ex);
      };
      add(id(x + 1, y), 1.0, 0.0);
      if (y + 1 < ny) {
        const int shift = y % 2;  // odd rows sit half a spacing right
        add(id(x + shift - 1, y + 1), -0.5, 0.8660254037844386);
        add(id(x + shift, y + 1), 0.5, 0.8660254037844386);
      }
    }
  return p;
}

TEST(ContactSchedule, WhatRunsAtOnceSharesNoParticleAndEveryContactIsVisitedOnce) {
  const Packing p = triangular(128, 96);  // 36,736 contacts: 9 tiles of 2 sum blocks
  ContactSchedule S;
  S.build(p.i.size(), p.i.data(), p.j.data(), p.particles);
  ASSERT_EQ(S.tile, 2 * sum_block);
  ASSERT_EQ(S.tiles(), 9u);
  // Inner contacts: each particle's inner contacts all in one tile.
  std::vector<int> owner(p.particles, -1);
  std::size_t inner = 0;
  for (std::size_t k = 0; k < p.i.size(); ++k) {
    if (S.seam[k]) continue;
    ++inner;
    const int t = static_cast<int>(k / S.tile);
    for (Index q : {p.i[k], p.j[k]}) {
      if (q == no_particle) continue;
      ASSERT_TRUE(owner[q] == -1 || owner[q] == t) << "particle " << q << " in two tiles' inner contacts";
      owner[q] = t;
    }
  }
  // Seams: within a phase no particle in two groups (the inner contacts run in a phase before);
  // every seam contact in exactly one group.
  std::vector<int> seen(p.i.size(), 0);
  std::size_t groups_used[2] = {0, 0};
  for (int ph = 0; ph < 3; ++ph) {
    std::vector<int> group_of(p.particles, -1);
    for (std::int32_t g = S.phase_start[ph]; g < S.phase_start[ph + 1]; ++g) {
      if (ph < 2 && S.group_start[g + 1] > S.group_start[g]) ++groups_used[ph];
      for (std::int32_t q = S.group_start[g]; q < S.group_start[g + 1]; ++q) {
        const std::int32_t k = S.seam_order[q];
        ASSERT_TRUE(S.seam[k]);
        ++seen[k];
        if (q > S.group_start[g]) {
          EXPECT_LT(S.seam_order[q - 1], k);  // contact order within
        }
        for (Index r : {p.i[k], p.j[k]}) {
          if (r == no_particle) continue;
          ASSERT_TRUE(group_of[r] == -1 || group_of[r] == g)
              << "particle " << r << " in two groups of phase " << ph;
          group_of[r] = g;
        }
      }
    }
  }
  for (std::size_t k = 0; k < p.i.size(); ++k) EXPECT_EQ(seen[k], S.seam[k] ? 1 : 0) << "contact " << k;
  const std::size_t seams = p.i.size() - inner;
  EXPECT_EQ(groups_used[0], 4u);  // all 8 boundaries carry seams, 4 of each parity
  EXPECT_EQ(groups_used[1], 4u);
  EXPECT_LT(seams, p.i.size() / 4);
  std::printf("[ figures ] 128x96 packing: %zu contacts, %zu tiles of %zu, %zu seams (%.1f%%), "
              "%zu + %zu boundary groups\n",
              p.i.size(), S.tiles(), S.tile, seams, 100.0 * static_cast<double>(seams) / static_cast<double>(p.i.size()),
              groups_used[0], groups_used[1]);
}

// A solve of the packing's contacts with random velocities, normal forces and warm starts,
// mu_s > mu_d, a fifth of the contacts nearly unloaded (so contacts slip, start and passes
// release them): 1, 2 and 3 threads give the same end velocities, forces, states and heat.
TEST(ContactSchedule, FrictionSolveGivesTheSameBitsOn1To3Threads) {
  ASSERT_TRUE(threads_available()) << "built without OpenMP";
  const Packing p = triangular(96, 64);
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(-1.0, 1.0), pos(0.0, 1.0);
  const std::size_t np = p.particles, nc = p.i.size();
  std::vector<double> vx0(np), vy0(np), mob(np), sx(np), sy(np);
  for (std::size_t q = 0; q < np; ++q) {
    sx[q] = 1e-5 * u(rng);
    sy[q] = 1e-5 * u(rng);
    vx0[q] = sx[q] + 1e-5 * u(rng);
    vy0[q] = sy[q] + 1e-5 * u(rng);
    mob[q] = 0.1 * (1.0 + 0.2 * pos(rng));
  }
  FrictionContacts base;
  for (std::size_t k = 0; k < nc; ++k) {
    const double normal = k % 5 == 0 ? 1e-6 * pos(rng) : 0.01 * (1.0 + pos(rng));  // some slip
    base.add(p.i[k], p.j[k], p.tx[k], p.ty[k], normal, 0.6, 0.5, 0.0, 0, 0.0,
             1e-5 * u(rng));
    base.next_prior.push_back(static_cast<std::int8_t>(k % 7 == 0 ? (k % 2 ? 1 : -1) : 0));
  }
  FrictionParams fp;
  fp.tolerance = 1e-11;
  fp.max_sweeps = 60;  // converged or not, every sweep and line pass must give the same bits
  struct Result { std::vector<double> vx, vy, force, heat; std::vector<ContactState> state; FrictionStats st; };
  auto solve = [&](int threads) {
    set_threads(threads);
    FrictionContacts c = base;
    Result r{vx0, vy0, {}, {}, {}, {}};
    for (int kick = 0; kick < 2; ++kick)  // a second kick on the same contacts, warm-started
      r.st = friction_solve(c, r.vx.data(), r.vy.data(), mob.data(), 0.2, fp, sx.data(), sy.data(), np);
    set_threads(1);
    r.force = c.force;
    r.heat = c.heat;
    r.state = c.state;
    return r;
  };
  const Result one = solve(1);
  EXPECT_GT(one.st.sweeps, 2);  // more than a sweep: the order matters
  EXPECT_GT(one.st.counts[static_cast<int>(ContactState::slip)] + one.st.counts[static_cast<int>(ContactState::start)], 0);
  EXPECT_GT(one.st.counts[static_cast<int>(ContactState::stick)], 0);
  for (int t : {2, 3}) {
    const Result other = solve(t);
    EXPECT_EQ(0, std::memcmp(one.vx.data(), other.vx.data(), np * sizeof(double))) << t << " threads";
    EXPECT_EQ(0, std::memcmp(one.vy.data(), other.vy.data(), np * sizeof(double))) << t << " threads";
    EXPECT_EQ(0, std::memcmp(one.force.data(), other.force.data(), nc * sizeof(double))) << t << " threads";
    EXPECT_EQ(0, std::memcmp(one.heat.data(), other.heat.data(), nc * sizeof(double))) << t << " threads";
    EXPECT_TRUE(one.state == other.state) << t << " threads";
    EXPECT_EQ(one.st.sweeps, other.st.sweeps);
  }
  std::printf("[ figures ] 96x64 packing, %zu contacts, 2 kicks: %d sweeps and %d passes in the "
              "second, the same bits on 1, 2, 3 threads\n", nc, one.st.sweeps, one.st.passes);
}


// The ranks' plan of the shared solve (FrictionShare, MPI), checked without MPI: each rank's plan
// made alone from the same contacts, its messages recorded instead of sent. What every rank's
// sweeps and accounts read must reach it: a contact solved by exactly one rank, whose particles'
// changes in each phase go to every rank that keeps them, in lists both sides build alike.
class RecordedShare final : public FrictionShare {
 public:
  using FrictionShare::FrictionShare;
  double max(double v) override { return v; }
  void sum(double*, int) override {}
  bool same_on_all_ranks(std::uint64_t) override { return agree; }  // (each rank planned from the same contacts)
  bool agree = true;
  std::vector<Link> sent[6];  // the links of each swap, by tag
  using FrictionShare::Link;

 protected:
  void swap(std::vector<Link>& links, int tag) override { sent[tag] = links; }
  void allgather(const void*, int, void*, const std::vector<int>&, const std::vector<int>&, bool) override {}
  void or_bytes(std::uint8_t*, int) override {}
};

TEST(FrictionShare, EveryContactHasOneRankAndEveryChangeReachesTheRanksThatNeedIt) {
  const Packing p = triangular(128, 96);  // 12,288 particles in 6 sum blocks, 9 tiles
  const std::size_t n = p.i.size(), np = p.particles;
  ContactSchedule S;
  S.build(n, p.i.data(), p.j.data(), np);
  const int ranks = 3;
  std::vector<int> block_owner(block_count(np));
  for (std::size_t b = 0; b < block_owner.size(); ++b) block_owner[b] = static_cast<int>(b * ranks / block_owner.size());
  auto owner_of = [&](Index q) { return block_owner[static_cast<std::size_t>(q) / sum_block]; };
  std::vector<std::unique_ptr<RecordedShare>> R;
  FrictionContacts c;
  c.resize(n);
  std::vector<BodyHot> body(np);
  for (int r = 0; r < ranks; ++r) {
    R.push_back(std::make_unique<RecordedShare>(r, ranks, block_owner));
    ASSERT_TRUE(R[r]->plan(S, p.i.data(), p.j.data(), np));
    ASSERT_FALSE(R[r]->plan(S, p.i.data(), p.j.data(), np));  // kept for the same schedule
    for (int ph = 0; ph < 4; ++ph) R[r]->after_phase(ph, body.data());
    R[r]->send_results(c);
    double* none[1] = {c.u_end.data()};
    R[r]->exchange_needed(none, 0);
  }
  // One solver per contact, inside its tile's ranges.
  std::vector<int> solver(n, -1);
  for (int r = 0; r < ranks; ++r)
    for (std::size_t t = 0; t < S.tiles(); ++t)
      for (auto q = static_cast<std::size_t>(R[r]->range_start[t]); q < static_cast<std::size_t>(R[r]->range_start[t + 1]); ++q)
        for (auto k = R[r]->ranges[q].first; k < R[r]->ranges[q].second; ++k) {
          ASSERT_EQ(solver[k], -1) << "contact " << k << " solved by two ranks";
          ASSERT_EQ(static_cast<std::size_t>(k) / S.tile, t);
          solver[k] = r;
        }
  for (std::size_t k = 0; k < n; ++k) ASSERT_NE(solver[k], -1) << "contact " << k << " solved by no rank";
  EXPECT_GT(std::count(solver.begin(), solver.end(), 1), static_cast<long>(n / 5));  // (the work is shared)
  // Each phase: the particles a contact changes, by its solver.
  std::vector<int> phase(n, 0);
  for (int ph = 0; ph < 3; ++ph)
    for (std::int32_t g = S.phase_start[ph]; g < S.phase_start[ph + 1]; ++g)
      for (std::int32_t q = S.group_start[g]; q < S.group_start[g + 1]; ++q) phase[S.seam_order[q]] = ph + 1;
  auto link = [&](int r, int s, int tag) -> const RecordedShare::Link& {
    for (const auto& L : R[r]->sent[tag])
      if (L.rank == s) return L;
    throw std::logic_error("no link");
  };
  for (int ph = 0; ph < 4; ++ph)
    for (int r = 0; r < ranks; ++r)
      for (int s = 0; s < ranks; ++s) {
        if (r == s) continue;
        const auto& out = link(r, s, ph).send[ph];
        EXPECT_EQ(out, link(s, r, ph).recv[ph]) << "phase " << ph << ", rank " << r << " to " << s;
        // Every particle r changes in this phase that s keeps (s solves one of its contacts, owns a
        // tile holding one, or owns it) is in the list, once.
        std::set<Index> listed(out.begin(), out.end());
        EXPECT_EQ(listed.size(), out.size());
        std::set<Index> keeps;
        for (std::size_t k = 0; k < n; ++k) {
          const bool tile_of_s = R[s]->owns_tile(k / S.tile);
          for (Index q : {p.i[k], p.j[k]})
            if (q != no_particle && (solver[k] == s || tile_of_s || owner_of(q) == s)) keeps.insert(q);
        }
        for (std::size_t k = 0; k < n; ++k) {
          if (phase[k] != ph || solver[k] != r || (ph == 0 && S.seam[k])) continue;
          for (Index q : {p.i[k], p.j[k]})
            if (q != no_particle && keeps.count(q)) EXPECT_TRUE(listed.count(q)) << "particle " << q << " phase " << ph;
        }
      }
  // The solve's results and the needed particles: both sides' lists alike.
  for (int r = 0; r < ranks; ++r)
    for (int s = 0; s < ranks; ++s) {
      if (r == s) continue;
      EXPECT_EQ(link(r, s, 4).res_send, link(s, r, 4).res_recv);
      EXPECT_EQ(link(r, s, 5).need_send, link(s, r, 5).need_recv);
    }
}

// Ranks whose contacts differ stop with one line instead of waiting on each other's messages.
TEST(FrictionShare, RanksThatDisagreeOnTheContactsStop) {
  const Packing p = triangular(64, 32);
  ContactSchedule S;
  S.build(p.i.size(), p.i.data(), p.j.data(), p.particles);
  RecordedShare share(0, 2, std::vector<int>(block_count(p.particles), 0));
  share.agree = false;
  try {
    share.plan(S, p.i.data(), p.j.data(), p.particles);
    ADD_FAILURE() << "planned although the ranks disagree";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("the ranks disagree on the friction solve's contacts"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace lsm
