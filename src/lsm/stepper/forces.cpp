#include "lsm/stepper/forces.hpp"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <stdexcept>
#include <type_traits>

#include "lsm/core/threads.hpp"
#include "lsm/dem/dem_forces.hpp"
#include "lsm/physics/interactions.hpp"
#include "lsm/stepper/bond_kernels.hpp"

namespace lsm {
namespace {

constexpr std::size_t block = 256;  // bonds / pairs per pass of the block kernels
static_assert(sum_block % block == 0);

// Chunks per thread: taken in turn by whichever thread is free (on a shared machine a thread that
// lost its core for a while holds up the loop's end by half its share, not all of it). Two, not
// more: each chunk boundary costs the particles either side (forces deferred and added in one
// thread, blocks finished after the loop); 8 a thread made the 1M lattice's 2-thread step 20% slower.
constexpr int chunks_per_thread = 2;

// Threads split the bonds (and the pairs) into contiguous chunks of whole sum blocks. A particle
// whose every bond lies in one chunk is that chunk's to write; the forces on the few particles
// with bonds in two chunks are written down in bond order and added after the loop, chunk by
// chunk, so every particle's force is summed in bond order: exactly the single-thread result.
struct Partition {
  std::uint64_t stamp = 0;
  const void* data = nullptr;
  std::size_t items = 0, particles = 0;
  int chunks = 0;
  std::vector<std::size_t> start;    // chunk t: items [start[t], start[t + 1])
  std::vector<std::int32_t> owner;   // chunk writing the particle, or -1: one that waits
  std::vector<std::size_t> own_begin, own_end;  // chunk t's longest run of items it owns both ends of
  // For bond_forces_finishing: the sum blocks of particles each chunk finishes (ascending, from
  // plan_start[t]), those whose particles it alone touches; the rest (`after`) once all are done.
  bool planned = false;
  std::vector<std::uint32_t> plan, after;
  std::vector<std::size_t> plan_start;
};
struct Deferred { Index k; double fx, fy; };

// Which per-bond values are the same for every bond of a list (a regular lattice has one r0, an
// unbreakable or uniformly strong one one r_cut, most models one stiffness class): the bond loop
// then reads slot 0 of that array (index & 0, in L1) instead of streaming it, 18 of the 28 bytes
// a bond of the plain lattice. r0 and r_cut found by one scan per list layout (BondList::
// ends_stamp); k when the list has one stiffness class.
struct SameValues {
  std::uint64_t stamp = 0;
  const void* r0 = nullptr;
  std::size_t items = 0;
  std::size_t r0_mask = ~std::size_t{0}, cut_mask = ~std::size_t{0};
  bool ordered = false;  // every bond has i < j, the list sorted by i (bond_forces_finishing)
};
bool all_same(const double* v, std::size_t n) {
  for (std::size_t q = 1; q < n; ++q)
    if (std::memcmp(v + q, v, sizeof(double)) != 0) return false;
  return true;
}
struct Scratch {
  Partition bonds, pairs;
  std::vector<std::uint32_t> all_blocks;  // 0, 1, 2, ...: one chunk finishes every block
  SameValues same[2];  // the model's list and an MPI rank's sub-list, used by turns
  std::vector<std::vector<Deferred>> deferred;
  std::vector<std::vector<std::size_t>> to_break;
  std::vector<double> bond_u;  // each bond's energy, on several chunks (bond_pass)
};
Scratch& scratch() {
  static thread_local Scratch s;
  return s;
}

void partition(Partition& part, std::uint64_t stamp, const Index* ii, const Index* jj,
               std::size_t items, std::size_t particles, int chunks) {
  if (part.stamp == stamp && part.data == ii && part.items == items && part.particles == particles &&
      part.chunks == chunks)
    return;
  part.stamp = stamp;
  part.data = ii;
  part.items = items;
  part.particles = particles;
  part.chunks = chunks;
  part.planned = false;
  const std::size_t blocks = block_count(items);
  part.start.resize(static_cast<std::size_t>(chunks) + 1);
  for (int t = 0; t <= chunks; ++t)
    part.start[t] = std::min(items, blocks * static_cast<std::size_t>(t) / chunks * sum_block);
  part.owner.assign(particles, -2);  // -2: no item touches it yet
  for (int t = 0; t < chunks; ++t)
    for (std::size_t q = part.start[t]; q < part.start[t + 1]; ++q)
      for (const Index k : {ii[q], jj[q]}) {
        std::int32_t& o = part.owner[k];
        o = (o == -2 || o == t) ? t : -1;
      }
  // Each chunk's longest run of items whose both ends it owns (most of a spatially sorted list).
  part.own_begin.assign(chunks, 0);
  part.own_end.assign(chunks, 0);
  for (int t = 0; t < chunks; ++t) {
    std::size_t run = part.start[t];
    for (std::size_t q = part.start[t]; q < part.start[t + 1]; ++q) {
      if (part.owner[ii[q]] != t || part.owner[jj[q]] != t) { run = q + 1; continue; }
      if (q + 1 - run > part.own_end[t] - part.own_begin[t]) {
        part.own_begin[t] = run;
        part.own_end[t] = q + 1;
      }
    }
  }
}

const SameValues& same_values(Scratch& s, const BondList& b) {
  for (SameValues& v : s.same)
    if (v.stamp == b.ends_stamp && v.r0 == b.r0.data() && v.items == b.size()) return v;
  std::swap(s.same[0], s.same[1]);  // the older entry goes
  SameValues& v = s.same[0];
  const std::size_t n = b.size();
  v.stamp = b.ends_stamp;
  v.r0 = b.r0.data();
  v.items = n;
  v.r0_mask = all_same(b.r0.data(), n) ? 0 : ~std::size_t{0};
  v.cut_mask = all_same(b.r_cut.data(), n) ? 0 : ~std::size_t{0};
  v.ordered = true;
  for (std::size_t q = 0; q < n && v.ordered; ++q)
    v.ordered = b.i[q] < b.j[q] && (q == 0 || b.i[q - 1] <= b.i[q]);
  return v;
}

// Which chunk finishes each sum block of particles: the one chunk that touches its particles
// (owner t or -2, untouched), else none (the block waits for the end of the loop).
void plan_finishing(Partition& part, std::size_t particles) {
  if (part.planned) return;
  const std::size_t blocks = block_count(particles);
  std::vector<std::vector<std::uint32_t>> per(part.chunks);
  part.after.clear();
  for (std::size_t b = 0; b < blocks; ++b) {
    std::int32_t chunk = -2;  // -2: none yet, -1: more than one
    for (std::size_t k = b * sum_block; k < std::min(particles, (b + 1) * sum_block); ++k) {
      const std::int32_t o = part.owner[k];
      if (o == -2) continue;
      chunk = (o == -1 || (chunk != -2 && chunk != o)) ? -1 : o;
      if (chunk == -1) break;
    }
    if (chunk >= 0) per[chunk].push_back(static_cast<std::uint32_t>(b));
    else part.after.push_back(static_cast<std::uint32_t>(b));
  }
  part.plan.clear();
  part.plan_start.assign(1, 0);
  for (const auto& c : per) {
    part.plan.insert(part.plan.end(), c.begin(), c.end());
    part.plan_start.push_back(part.plan.size());
  }
  part.planned = true;
}

// Adds the forces that waited, chunk by chunk (so in bond / pair order).
void add_deferred(Scratch& s, int chunks, double* fx, double* fy) {
  for (int t = 0; t < chunks; ++t)
    for (const Deferred& d : s.deferred[t]) { fx[d.k] += d.fx; fy[d.k] += d.fy; }
}

// Two passes over blocks of bonds, with the same arithmetic as one loop: first the geometry and
// force of each bond (independent per bond: bond_kernels.cpp does 2, 4 or 8 at a time, the sqrt
// and division being the cost), then the accumulation into the particles in bond order (so the sums round exactly as before).
// Bonds [q_begin, q_end) of chunk `me`; with Split, only particles the chunk owns are written
// (the bonds [own_begin, own_end) have both ends owned: no test there).
// Finishing (an ordered list, see SameValues): the chunk's blocks of particles (fin) are handed to
// fin.done as soon as the next bond's i is past them: with i < j in i order, no later bond touches them.
struct FinishRun {
  const std::uint32_t* block = nullptr;
  std::size_t count = 0;
  BlockFinisher* done = nullptr;
};
// Energy: each bond that holds and whose i is in [book->k0, book->k1) is booked into `book` as it
// is added (EnergyBook's order), the others' energy left in per_bond (if given); without Energy,
// with per_bond, the kernel leaves every bond's energy there.
template <bool Split, bool Finishing, bool Energy>
void bond_loop(Model& m, const BondList& b, const SameValues& same, std::size_t q_begin,
               std::size_t q_end, const std::int32_t* owner, int me, std::vector<std::size_t>& to_break,
               std::vector<Deferred>& deferred, bool breaking, const FinishRun& fin,
               const EnergyBook* book, double* per_bond, std::size_t own_begin = 0, std::size_t own_end = 0) {
  ParticleStore& p = m.particles;
  const double lx = m.box.length[0], ly = m.box.length[1];
  double* __restrict fx = p.fx.data();
  double* __restrict fy = p.fy.data();
  const double* __restrict x = p.x.data();
  const double* __restrict y = p.y.data();
  const Index* __restrict bi = b.i.data();
  const Index* __restrict bj = b.j.data();
  const std::int8_t* __restrict imx = b.image_x.data();
  const std::int8_t* __restrict imy = b.image_y.data();
  const std::uint16_t* __restrict kc = b.k_class.data();
  const double* __restrict kk = b.stiffness.data();
  const double* __restrict br0 = b.r0.data();
  const double* __restrict rcut = b.r_cut.data();
  const std::size_t cm = same.cut_mask;  // 0: slot 0 only
  const std::size_t km = b.stiffness.size() == 1 ? 0 : ~std::size_t{0};
  const BondRun run{x, y, bi, bj, imx, imy, kc, kk, br0, same.r0_mask, km, lx, ly};
  const BondKernelFn kernel = bond_kernel_function();  // scalar, SSE2, AVX2 or AVX-512: same bits
  double fbx[block], fby[block], rb[block], ub[block];
  double* __restrict booked = Energy ? book->partial : nullptr;
  const std::size_t b0 = Energy ? book->k0 : 0, b1 = Energy ? book->k1 : 0;
  std::size_t f = 0;  // fin.block[f]: the next block to finish
  Index cur = -1;     // particle whose force is held in ax, ay instead of fx, fy
  double ax = 0, ay = 0;
  // Every r_cut infinite (one value, in slot 0): no bond can break, and none ever did, so no slot
  // is dead either (dead slots are bonds that broke; an MPI rank's sub-list does not count its
  // own): the adding pass then skips the two tests of each bond.
  const bool checks = b.dead() > 0 ||
                      !(cm == 0 && b.size() > 0 && rcut[0] == std::numeric_limits<double>::infinity());
  auto add_block = [&](std::size_t q0, std::size_t len, auto checked, auto split) {
    constexpr bool Owners = decltype(split)::value;  // test each end's owner
    for (std::size_t t = 0; t < len; ++t) {
      const std::size_t q = q0 + t;
      if constexpr (decltype(checked)::value) {
        const bool dead = imx[q] == BondList::dead_image;  // broken in an earlier pass
        if ((rb[t] > rcut[q & cm] && breaking) || dead) [[unlikely]] {
          if (!dead) to_break.push_back(q);
          continue;
        }
      }
      const Index i = bi[q], j = bj[q];
      if constexpr (Energy) {
        const auto ii = static_cast<std::size_t>(i);
        if (ii >= b0 && ii < b1) booked[energy_slot(i, j)] += ub[t];
        else if (per_bond) per_bond[q] = ub[t];
      }
      if constexpr (Owners) {
        if (owner[i] != me) [[unlikely]] {
          deferred.push_back({i, fbx[t], fby[t]});
          if (owner[j] != me) deferred.push_back({j, -fbx[t], -fby[t]});
          else if (j == cur) { ax -= fbx[t]; ay -= fby[t]; }
          else { fx[j] -= fbx[t]; fy[j] -= fby[t]; }
          continue;
        }
      }
      // Consecutive bonds mostly share i (the lattice lists them by i): its force stays in a
      // register across them, updated in the same order as through memory.
      if (i != cur) {
        if (cur >= 0) { fx[cur] = ax; fy[cur] = ay; }
        cur = i; ax = fx[i]; ay = fy[i];
      }
      ax += fbx[t]; ay += fby[t];
      if (Owners && owner[j] != me) [[unlikely]] {
        deferred.push_back({j, -fbx[t], -fby[t]});
      } else if (j == cur) [[unlikely]] {
        ax -= fbx[t]; ay -= fby[t];
      } else {
        fx[j] -= fbx[t]; fy[j] -= fby[t];
      }
    }
  };
  for (std::size_t q0 = q_begin; q0 < q_end; q0 += block) {
    const std::size_t len = std::min(block, q_end - q0);
    kernel(run, q0, len, rb, fbx, fby, Energy ? ub : (per_bond ? per_bond + q0 : nullptr));
    // A block within the chunk's run of bonds whose both ends it owns adds without the tests.
    const bool owners = Split && !(q0 >= own_begin && q0 + len <= own_end);
    if (checks && owners) add_block(q0, len, std::true_type{}, std::true_type{});
    else if (checks) add_block(q0, len, std::true_type{}, std::false_type{});
    else if (owners) add_block(q0, len, std::false_type{}, std::true_type{});
    else add_block(q0, len, std::false_type{}, std::false_type{});
    if constexpr (Finishing) {
      const std::size_t ready = q0 + len < q_end ? static_cast<std::size_t>(bi[q0 + len]) : 0;
      while (f < fin.count && (fin.block[f] + std::size_t{1}) * sum_block <= ready) {
        if (cur >= 0) { fx[cur] = ax; fy[cur] = ay; cur = -1; }
        fin.done->finish(fin.block[f++]);
      }
    }
  }
  if (cur >= 0) { fx[cur] = ax; fy[cur] = ay; }
  if constexpr (Finishing)
    for (; f < fin.count; ++f) fin.done->finish(fin.block[f]);
}

// Pairs [q_begin, q_end) of chunk `me` (see bond_loop), by blocks: first the separation of every
// pair, listing the touching ones without a branch (the pairs of broken bonds join the list in
// the order they broke, so their particles are far apart in memory: with no branch to mispredict
// the core overlaps those loads), their particles' forces fetched; then the touching pairs'
// forces in pair order, with the arithmetic of one loop.
template <bool Split>
void pair_loop(Model& m, const PairList& pl, std::size_t q_begin, std::size_t q_end,
               const std::int32_t* owner, int me, std::vector<Deferred>& deferred) {
  ParticleStore& p = m.particles;
  const double lx = m.box.length[0], ly = m.box.length[1], k = m.contact_k;
  double* fx = p.fx.data();
  double* fy = p.fy.data();
  const double* x = p.x.data();
  const double* y = p.y.data();
  const Index* pi = pl.i.data();
  const Index* pj = pl.j.data();
  double dxb[block], dyb[block], r2b[block];
  std::uint16_t hit[block];
  for (std::size_t q0 = q_begin; q0 < q_end; q0 += block) {
    const std::size_t len = std::min(block, q_end - q0);
    std::size_t n = 0;
    for (std::size_t t = 0; t < len; ++t) {
      const std::size_t q = q0 + t;
      const Index i = pi[q], j = pj[q];
      const double dx = x[j] - x[i] + pl.image_x[q] * lx;
      const double dy = y[j] - y[i] + pl.image_y[q] * ly;
      const double r2 = dx * dx + dy * dy;
      const double r0 = pl.r0[q];
      dxb[t] = dx;
      dyb[t] = dy;
      r2b[t] = r2;
      hit[n] = static_cast<std::uint16_t>(t);
      n += r2 < r0 * r0;
    }
    for (std::size_t h = 0; h < n; ++h) {
      const std::size_t q = q0 + hit[h];
      __builtin_prefetch(fx + pi[q], 1);
      __builtin_prefetch(fy + pi[q], 1);
      __builtin_prefetch(fx + pj[q], 1);
      __builtin_prefetch(fy + pj[q], 1);
    }
    for (std::size_t h = 0; h < n; ++h) {
      const std::size_t t = hit[h], q = q0 + t;
      const Index i = pi[q], j = pj[q];
      const double dx = dxb[t], dy = dyb[t], r0 = pl.r0[q];
      const double r = std::sqrt(r2b[t]);
      const double s = repulsion_force_factor(k, r0, r);
      if (!Split || owner[i] == me) { fx[i] += s * dx; fy[i] += s * dy; }
      else deferred.push_back({i, s * dx, s * dy});
      if (!Split || owner[j] == me) { fx[j] -= s * dx; fy[j] -= s * dy; }
      else deferred.push_back({j, -(s * dx), -(s * dy)});
    }
  }
}

// Bond loop over the threads: one chunk each (see Partition); with `done`, each block of
// particles is finished by the chunk that alone touches it, the others after the loop.
void bond_pass(Model& m, const BondList& bonds, std::vector<std::size_t>& to_break, bool breaking,
               BlockFinisher* done, const EnergyBook* book) {
  Scratch& s = scratch();
  const std::size_t nb = bonds.size(), blocks = block_count(nb), np = m.particles.size();
  const int nt = threads();
  const int chunks = static_cast<int>(std::min<std::size_t>(nt > 1 ? nt * chunks_per_thread : 1, std::max<std::size_t>(blocks, 1)));
  const SameValues& same = same_values(s, bonds);
  // One instantiation per (split, finishing, energy). The energy: one chunk books every bond
  // as it adds it; several chunks of a list sorted by i book the bonds of the blocks of particles
  // that lie in one chunk alone, and leave the rest (the blocks across a chunk's edge) in
  // s.bond_u, booked after the loop in bond order (of an unsorted list, every bond so).
  const bool by_chunk = book && chunks > 1 && same.ordered;
  if (book && chunks > 1) s.bond_u.resize(nb);
  double* per_bond = book && chunks > 1 ? s.bond_u.data() : nullptr;
  auto loop = [&](auto split, auto finishing, auto energy, std::size_t q0, std::size_t q1,
                  const std::int32_t* owner, int me, std::vector<std::size_t>& breaks,
                  std::vector<Deferred>& deferred, const FinishRun& fin, const EnergyBook* bk) {
    bond_loop<decltype(split)::value, decltype(finishing)::value, decltype(energy)::value>(
        m, bonds, same, q0, q1, owner, me, breaks, deferred, breaking, fin, bk, per_bond,
        owner ? s.bonds.own_begin[me] : 0, owner ? s.bonds.own_end[me] : 0);
  };
  auto run = [&](auto split, std::size_t q0, std::size_t q1, const std::int32_t* owner, int me,
                 std::vector<std::size_t>& breaks, std::vector<Deferred>& deferred,
                 const FinishRun& fin, const EnergyBook* bk) {
    using F = std::false_type;
    if (done) loop(split, std::true_type{}, F{}, q0, q1, owner, me, breaks, deferred, fin, nullptr);
    else if (bk) loop(split, F{}, std::true_type{}, q0, q1, owner, me, breaks, deferred, fin, bk);
    else loop(split, F{}, F{}, q0, q1, owner, me, breaks, deferred, fin, nullptr);
  };
  if (chunks <= 1) {
    static thread_local std::vector<Deferred> none;
    FinishRun fin;
    if (done) {
      const std::size_t pb = block_count(np);
      for (std::size_t b = s.all_blocks.size(); b < pb; ++b) s.all_blocks.push_back(static_cast<std::uint32_t>(b));
      fin = {s.all_blocks.data(), pb, done};
    }
    run(std::false_type{}, 0, nb, nullptr, 0, to_break, none, fin, book);
    return;
  }
  partition(s.bonds, bonds.ends_stamp, bonds.i.data(), bonds.j.data(), nb, np, chunks);
  if (done) plan_finishing(s.bonds, np);
  s.deferred.resize(chunks);
  s.to_break.resize(chunks);
  const Partition& part = s.bonds;
  const std::int32_t* owner = part.owner.data();
  const Index* bi = bonds.i.data();
  auto block_of = [&](std::size_t q) { return static_cast<std::size_t>(bi[q]) / sum_block; };
#pragma omp parallel for schedule(dynamic, 1) num_threads(std::min(nt, chunks))
  for (int t = 0; t < chunks; ++t) {
    s.deferred[t].clear();
    s.to_break[t].clear();
    FinishRun fin;
    if (done) fin = {part.plan.data() + part.plan_start[t], part.plan_start[t + 1] - part.plan_start[t], done};
    const std::size_t q0 = part.start[t], q1 = part.start[t + 1];
    EnergyBook mine{nullptr, 0, 0};  // the blocks of particles whose bonds lie in this chunk alone
    if (by_chunk && q1 > q0) {
      const std::size_t lo = block_of(q0) + (q0 > 0 && block_of(q0 - 1) == block_of(q0) ? 1 : 0);
      const std::size_t hi = block_of(q1 - 1) + (q1 < nb && block_of(q1) == block_of(q1 - 1) ? 0 : 1);
      mine = {book->partial, std::max(book->k0, lo * sum_block), std::min(book->k1, std::max(lo, hi) * sum_block)};
    }
    run(std::true_type{}, q0, q1, owner, t, s.to_break[t], s.deferred[t], fin, by_chunk ? &mine : nullptr);
  }
  add_deferred(s, chunks, m.particles.fx.data(), m.particles.fy.data());
  for (int t = 0; t < chunks; ++t)
    to_break.insert(to_break.end(), s.to_break[t].begin(), s.to_break[t].end());
  if (per_bond) {  // the bonds left to book after the loop: those that hold, in bond order
    const Index* bj = bonds.j.data();
    auto book_range = [&](std::size_t q0, std::size_t q1) {
      // to_break[next]: the next bond left out (ascending)
      std::size_t next = static_cast<std::size_t>(std::lower_bound(to_break.begin(), to_break.end(), q0) - to_break.begin());
      for (std::size_t q = q0; q < q1; ++q) {
        if (next < to_break.size() && to_break[next] == q) {
          ++next;
          continue;
        }
        const auto i = static_cast<std::size_t>(bi[q]);
        if (bonds.alive(q) && i >= book->k0 && i < book->k1) book->partial[energy_slot(bi[q], bj[q])] += per_bond[q];
      }
    };
    if (by_chunk) {  // the blocks of particles across a chunk's edge, each once
      auto from = [&](std::size_t k) {
        return static_cast<std::size_t>(std::lower_bound(bi, bi + nb, static_cast<Index>(std::min(k, np))) - bi);
      };
      std::size_t last = ~std::size_t{0};
      for (int t = 1; t < chunks; ++t) {
        const std::size_t q = part.start[t];
        if (q == 0 || q >= nb || block_of(q - 1) != block_of(q) || block_of(q) == last) continue;
        last = block_of(q);
        book_range(from(last * sum_block), from((last + 1) * sum_block));
      }
    } else {
      book_range(0, nb);
    }
  }
  if (done) {
    const std::size_t na = part.after.size();
    if (na > 1) {  // (no region of one thread: for_blocks)
#pragma omp parallel for schedule(dynamic, 1) num_threads(nt)
      for (std::size_t a = 0; a < na; ++a) done->finish(part.after[a]);
    } else {
      for (std::size_t a = 0; a < na; ++a) done->finish(part.after[a]);
    }
  }
}

}  // namespace

void bond_forces(Model& m, const BondList& bonds, std::vector<std::size_t>& to_break, bool breaking,
                 const EnergyBook* book) {
  bond_pass(m, bonds, to_break, breaking, nullptr, book);
}

namespace {
bool finish_in_order(const BondList& b) {
  if (b.dead() > 0 || b.size() == 0) return b.dead() == 0;
  const SameValues& same = same_values(scratch(), b);
  return same.ordered && same.cut_mask == 0 && b.r_cut[0] == std::numeric_limits<double>::infinity();
}
}  // namespace

bool bonds_finish_in_order(const Model& m) { return finish_in_order(m.bonds); }

void bond_forces_finishing(Model& m, const BondList& bonds, BlockFinisher& done) {
  if (!finish_in_order(bonds)) throw std::logic_error("bond_forces_finishing on bonds out of order or breakable");
  static thread_local std::vector<std::size_t> to_break;
  to_break.clear();
  bond_pass(m, bonds, to_break, false, &done, nullptr);
}

void pair_forces(Model& m, const PairList& pl) {
  Scratch& s = scratch();
  const std::size_t np = pl.size(), blocks = block_count(np);
  const int nt = threads();
  const int chunks = static_cast<int>(std::min<std::size_t>(nt > 1 ? nt * chunks_per_thread : 1, std::max<std::size_t>(blocks, 1)));
  if (chunks <= 1) {
    static thread_local std::vector<Deferred> none;
    pair_loop<false>(m, pl, 0, np, nullptr, 0, none);
    return;
  }
  partition(s.pairs, pl.stamp, pl.i.data(), pl.j.data(), np, m.particles.size(), chunks);
  s.deferred.resize(chunks);
  const std::int32_t* owner = s.pairs.owner.data();
#pragma omp parallel for schedule(dynamic, 1) num_threads(std::min(nt, chunks))
  for (int t = 0; t < chunks; ++t) {
    s.deferred[t].clear();
    pair_loop<true>(m, pl, s.pairs.start[t], s.pairs.start[t + 1], owner, t, s.deferred[t]);
  }
  add_deferred(s, chunks, m.particles.fx.data(), m.particles.fy.data());
}

// Walls push with the repulsion law, the particle's radius as contact distance.
void wall_forces(Model& m, std::vector<WallCandidates>& lists, double time) {
  ParticleStore& p = m.particles;
  for (std::size_t w = 0; w < m.walls.size(); ++w) {
    const Wall& wall = m.walls[w];
    WallCandidates& c = lists[w];
    double sx = 0, sy = 0;
    for (const Index i : c.particle) {
      const double d = wall.distance(p.x[i], p.y[i], time), r = p.radius[i];
      if (d >= r) continue;
      const double push = wall.k * (r - d);
      p.fx[i] += push * wall.normal[0];
      p.fy[i] += push * wall.normal[1];
      sx += push * wall.normal[0];
      sy += push * wall.normal[1];
    }
    c.force = {sx, sy};
  }
}

void potential_blocks(const Model& m, const PairList* pairs, const std::vector<WallCandidates>* walls,
                      double time, const EnergyBook& book) {
  const ParticleStore& p = m.particles;
  const double lx = m.box.length[0], ly = m.box.length[1];
  const double* __restrict x = p.x.data();
  const double* __restrict y = p.y.data();
  double* __restrict out = book.partial;
  auto booked = [&](Index i) { return static_cast<std::size_t>(i) >= book.k0 && static_cast<std::size_t>(i) < book.k1; };
  if (pairs) {
    const PairList& pl = *pairs;
    const double k = m.contact_k;
    for (std::size_t q = 0; q < pl.size(); ++q) {
      const Index i = pl.i[q], j = pl.j[q];
      if (!booked(i)) continue;
      const double dx = x[j] - x[i] + pl.image_x[q] * lx;
      const double dy = y[j] - y[i] + pl.image_y[q] * ly;
      const double r2 = dx * dx + dy * dy, r0 = pl.r0[q];
      if (r2 < r0 * r0) out[energy_slot(i, j)] += repulsion_energy(k, r0, std::sqrt(r2));
    }
  }
  if (walls) {
    for (std::size_t w = 0; w < m.walls.size(); ++w) {
      const Wall& wall = m.walls[w];
      for (const Index i : (*walls)[w].particle) {
        if (!booked(i)) continue;
        const double d = wall.distance(x[i], y[i], time), r = p.radius[i];
        if (d < r) out[energy_slot(i, 0)] += 0.5 * wall.k * (r - d) * (r - d);
      }
    }
  }
}

double potential_total(const std::vector<double>& partial) {
  double u = 0;
  for (std::size_t b = 0; b + 3 < partial.size(); b += 4)
    u += (partial[b] + partial[b + 1]) + (partial[b + 2] + partial[b + 3]);
  return u;
}

void body_forces(Model& m) { body_forces(m, 0, m.particles.size()); }

void body_forces(Model& m, std::size_t k0, std::size_t n) {
  ParticleStore& p = m.particles;
  const double gx = m.gravity[0], gy = m.gravity[1];
  // Body force on particles integrated by forces; an imposed motion absorbs it.
  const std::int16_t* group = p.motion_group.data();
  const double* mass = p.mass.data();
  double* fx = p.fx.data();
  double* fy = p.fy.data();
  // Without gravity every product is w * +0.0 = +0.0 (w >= 0 and finite): zeros, without
  // reading motion_group and mass (10 of the 26 bytes a particle of this pass).
  const bool split = threads() > 1 && n > k0 + sum_block;  // (no region of one thread: for_blocks)
  if (std::bit_cast<std::uint64_t>(gx) == 0 && std::bit_cast<std::uint64_t>(gy) == 0) {
    if (split) {
#pragma omp parallel for schedule(static) num_threads(threads())
      for (std::size_t k = k0; k < n; ++k) fx[k] = fy[k] = 0.0;
    } else {
      for (std::size_t k = k0; k < n; ++k) fx[k] = fy[k] = 0.0;
    }
    return;
  }
  auto weigh = [&](std::size_t k) {
    const double w = group[k] == free_motion ? mass[k] : 0.0;
    fx[k] = w * gx;
    fy[k] = w * gy;
  };
  if (split) {
#pragma omp parallel for schedule(static) num_threads(threads())
    for (std::size_t k = k0; k < n; ++k) weigh(k);
  } else {
    for (std::size_t k = k0; k < n; ++k) weigh(k);
  }
}

double broken_bond_fracture(const Model& m, std::size_t q, double half_step) {
  const ParticleStore& p = m.particles;
  const BondList& b = m.bonds;
  const Index i = b.i[q], j = b.j[q];
  const double dx = p.x[j] - p.x[i] + b.image_x[q] * m.box.length[0];
  const double dy = p.y[j] - p.y[i] + b.image_y[q] * m.box.length[1];
  const double r = std::sqrt(dx * dx + dy * dy);
  const double s = bond_force_factor(b.k(q), b.r0[q], r);
  const double opening = dx * (p.vx[j] - p.vx[i]) + dy * (p.vy[j] - p.vy[i]);
  return bond_energy(b.k(q), b.r0[q], r) - half_step * s * opening;
}

void retire_broken_bonds(Model& m, PairList& pairs, const std::vector<std::size_t>& to_break,
                         double half_step, ForcePass& out) {
  BondList& b = m.bonds;
  for (const std::size_t q : to_break) {  // ascending: their pairs join the contacts in bond order
    out.fracture += broken_bond_fracture(m, q, half_step);
    note_broken_bond(m, pairs, q);
    ++out.broken;
  }
  // Marked dead in place: the tail of the list is moved only when a sixteenth of it is dead
  // (each dead slot costs the bond loop about what a live bond does).
  for (const std::size_t q : to_break) b.kill(q);
  if (b.dead() * 16 > b.size()) b.compact();
}

ForcePass compute_forces(Model& m, NeighbourList& nl, double time, bool want_energy, bool breaking,
                         double half_step, bool reset_done) {
  PairList& pairs = nl.pairs();
  if (!reset_done) body_forces(m);
  ForcePass out;
  static thread_local std::vector<std::size_t> to_break;
  to_break.clear();
  // The DEM (dem/): bonds' shear and bending first, so its strength criterion breaks them before
  // their normal spring is applied below.
  const bool dem = m.dem.params.on;
  static thread_local DemPass dem_pass;  // (its heat blocks kept: a pass allocates nothing)
  dem_pass.fracture = dem_pass.heat = 0;
  dem_pass.broken = 0;
  // Each bond's energy booked by the bond pass, the pairs' and walls' after their forces.
  static thread_local std::vector<double> blocks_u;
  if (want_energy) blocks_u.assign(4 * block_count(m.particles.size()), 0.0);
  const EnergyBook book{blocks_u.data(), 0, m.particles.size()};
  dem_pass.book = want_energy ? &book : nullptr;
  if (dem) dem_bond_forces(m, pairs, breaking, half_step, dem_pass);
  bond_forces(m, m.bonds, to_break, breaking, want_energy ? &book : nullptr);
  retire_broken_bonds(m, pairs, to_break, half_step, out);
  if (dem) {  // contacts with shear springs, advanced only by the step's own force pass
    const double dt_advance = breaking ? 2.0 * half_step : 0.0;
    dem_heat_blocks(m, dem_pass);
    dem_contact_forces(m, pairs, dt_advance, dem_pass);
    if (!m.walls.empty()) dem_wall_forces(m, nl.walls(), time, dt_advance, dem_pass);
    if (want_energy) out.potential = potential_total(blocks_u);  // (its contacts' and walls' booked in its pass)
    dem_pass.book = nullptr;  // (the book is this pass's)
    out.fracture += dem_pass.fracture;
    out.broken += dem_pass.broken;
    out.heat = dem_heat_total(dem_pass.heat_blocks);
    return out;
  }
  pair_forces(m, pairs);
  if (!m.walls.empty()) wall_forces(m, nl.walls(), time);
  if (want_energy) {
    potential_blocks(m, &pairs, m.walls.empty() ? nullptr : &nl.walls(), time, book);
    out.potential = potential_total(blocks_u);
  }
  return out;
}

double broken_pair_r0(const Model& m, std::size_t q) {
  const BondList& b = m.bonds;
  return std::min(m.particles.radius[b.i[q]] + m.particles.radius[b.j[q]], b.r0[q]);
}

void note_broken_bond(Model& m, PairList& pairs, std::size_t q) {
  ParticleStore& p = m.particles;
  const BondList& b = m.bonds;
  const Index i = b.i[q], j = b.j[q];
  m.broken.add(pair_key(p.gid[i], p.gid[j]), b.r0[q]);
  pairs.add(i, j, b.image_x[q], b.image_y[q], broken_pair_r0(m, q));
  ++p.broken_bonds[i];
  ++p.broken_bonds[j];
}

void retire_broken_bond(Model& m, PairList& pairs, std::size_t q) {
  note_broken_bond(m, pairs, q);
  m.bonds.remove(q);
}

}  // namespace lsm
