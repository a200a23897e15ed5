#include "lsm/parallel/mpi_step.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <bit>
#include <stdexcept>

#include <sys/resource.h>

#include <fmt/format.h>

namespace lsm::parallel {

namespace {
int comm_rank(MPI_Comm c) {
  int r = 0;
  MPI_Comm_rank(c, &r);
  return r;
}
int comm_size(MPI_Comm c) {
  int s = 1;
  MPI_Comm_size(c, &s);
  return s;
}
constexpr int halo_tag = 9;
constexpr int friction_tag = 20;  // + the phase (0-3), 4 (the solve's results) or 5 (needed particles)
constexpr int halo_doubles = 4;  // x, y, vx, vy of a ghost (the break's opening reads velocities)
constexpr int dem_halo_doubles = 6;  // and the DEM's angle and spin
}  // namespace

// Blocks split so that each rank gets about the same work: a particle's kicks and drift, and a
// bond end's force evaluation. Integer prefix sums: every rank computes the same split. (Fewer
// blocks than ranks leave some ranks without particles: they take part in the collectives only.)
DistributedStep::DistributedStep(MPI_Comm comm, const Model& m)
    : comm_(comm), rank_(comm_rank(comm)), size_(comm_size(comm)) {
  counts_.resize(size_);
  displs_.resize(size_);
  split(m);
}

// Each rank's range of whole blocks, the block boundaries nearest to r / size of the work
// (particles plus bond ends).
void DistributedStep::split(const Model& m) {
  n_ = m.particles.size();
  const std::size_t blocks = block_count(n_);
  std::vector<std::uint64_t> work(blocks + 1, 0);
  for (std::size_t b = 0; b < blocks; ++b) work[b + 1] = std::min(n_, (b + 1) * sum_block) - b * sum_block;
  for (std::size_t q = 0; q < m.bonds.size(); ++q) {
    ++work[static_cast<std::size_t>(m.bonds.i[q]) / sum_block + 1];
    ++work[static_cast<std::size_t>(m.bonds.j[q]) / sum_block + 1];
  }
  for (std::size_t b = 0; b < blocks; ++b) work[b + 1] += work[b];
  const std::uint64_t total = work[blocks];
  block_start_.assign(size_ + 1, blocks);
  block_start_[0] = 0;
  std::size_t b = 0;
  const auto ranks = static_cast<std::uint64_t>(size_);
  for (int r = 1; r < size_; ++r) {
    const std::uint64_t target = static_cast<std::uint64_t>(r) * total;
    while (b < blocks && work[b + 1] * ranks <= target) ++b;
    if (b < blocks && target - work[b] * ranks > work[b + 1] * ranks - target) ++b;
    block_start_[r] = b;
  }
  block_owner_.assign(blocks, 0);
  for (int r = 0; r < size_; ++r)
    for (std::size_t q = block_start_[r]; q < block_start_[r + 1]; ++q) block_owner_[q] = r;
  k0_ = std::min(n_, first_block() * sum_block);
  k1_ = std::min(n_, last_block() * sum_block);
}

// The renumbered particles are split again, and every list derived from the old numbers is made
// anew at the next pass (the rebuild that follows gives new pairs; the bonds have a new stamp).
// The friction share's plan follows the new blocks; the contacts' memory that only another rank
// held (NaN here) is fetched by key after the next contact build, as after any rebuild.
void DistributedStep::order_changed(const Model& m) {
  split(m);
  bond_stamp_ = 0;
  builds_seen_ = -1;
  halo_dirty_ = true;
  if (friction_) shares_.add(*friction_);
  friction_.reset();
  ++migrations_;
}

double MpiFrictionShare::max(double v) {
  const double t0 = MPI_Wtime();
  double out = v;
  MPI_Allreduce(&v, &out, 1, MPI_DOUBLE, MPI_MAX, comm_);
  seconds += MPI_Wtime() - t0;
  return out;
}

void MpiFrictionShare::sum(double* v, int count) {
  const double t0 = MPI_Wtime();
  MPI_Allreduce(MPI_IN_PLACE, v, count, MPI_DOUBLE, MPI_SUM, comm_);
  seconds += MPI_Wtime() - t0;
}

bool MpiFrictionShare::same_on_all_ranks(std::uint64_t v) {
  const double t0 = MPI_Wtime();
  std::uint64_t both[2] = {v, ~v};  // the largest and the smallest, in one reduction
  MPI_Allreduce(MPI_IN_PLACE, both, 2, MPI_UINT64_T, MPI_MAX, comm_);
  seconds += MPI_Wtime() - t0;
  return both[0] == v && ~both[1] == v;
}

void MpiFrictionShare::swap(std::vector<Link>& links, int tag) {
  const double t0 = MPI_Wtime();
  requests_.clear();
  for (Link& L : links) {
    if (!L.recv_buf.empty()) {
      requests_.emplace_back();
      MPI_Irecv(L.recv_buf.data(), static_cast<int>(L.recv_buf.size()), MPI_DOUBLE, L.rank, friction_tag + tag,
                comm_, &requests_.back());
    }
    if (!L.send_buf.empty()) {
      bytes_sent += 8.0 * static_cast<double>(L.send_buf.size());
      requests_.emplace_back();
      MPI_Isend(L.send_buf.data(), static_cast<int>(L.send_buf.size()), MPI_DOUBLE, L.rank, friction_tag + tag,
                comm_, &requests_.back());
    }
  }
  messages += static_cast<std::int64_t>(requests_.size());
  MPI_Waitall(static_cast<int>(requests_.size()), requests_.data(), MPI_STATUSES_IGNORE);
  seconds += MPI_Wtime() - t0;
}

void MpiFrictionShare::allgather(const void* mine, int bytes, void* all, const std::vector<int>& counts,
                                 const std::vector<int>& displs, bool in_place) {
  const double t0 = MPI_Wtime();
  static const unsigned char none = 0;  // (an empty part's buffer: not null, which reads as in place)
  MPI_Allgatherv(in_place ? MPI_IN_PLACE : (mine ? mine : &none), in_place ? 0 : bytes,
                 in_place ? MPI_DATATYPE_NULL : MPI_BYTE, all, counts.data(), displs.data(), MPI_BYTE, comm_);
  seconds += MPI_Wtime() - t0;
}

void MpiFrictionShare::or_bytes(std::uint8_t* v, int count) {
  MPI_Allreduce(MPI_IN_PLACE, v, count, MPI_UNSIGNED_CHAR, MPI_BOR, comm_);
}

FrictionShare* DistributedStep::friction_share() {
  if (size_ > 64) return nullptr;  // (a particle's rank mask is 64 bits: the kick replicated beyond)
  if (!friction_) friction_ = std::make_unique<MpiFrictionShare>(comm_, rank_, size_, block_owner_);
  return friction_.get();
}

void DistributedStep::gather_blocks(std::vector<double>& partials, std::size_t per_block) {
  for (int r = 0; r < size_; ++r) {
    counts_[r] = static_cast<int>((block_start_[r + 1] - block_start_[r]) * per_block);
    displs_[r] = static_cast<int>(block_start_[r] * per_block);
  }
  MPI_Allgatherv(MPI_IN_PLACE, 0, MPI_DATATYPE_NULL, partials.data(), counts_.data(), displs_.data(),
                 MPI_DOUBLE, comm_);
}

double DistributedStep::max(double v) {
  double out = v;
  MPI_Allreduce(&v, &out, 1, MPI_DOUBLE, MPI_MAX, comm_);
  return out;
}

// Each rank's owned range of the given particle arrays to every rank (in place).
void DistributedStep::gather_owned(std::initializer_list<std::vector<double>*> arrays) {
  for (int r = 0; r < size_; ++r) {
    const std::size_t a = std::min(n_, block_start_[r] * sum_block), b = std::min(n_, block_start_[r + 1] * sum_block);
    counts_[r] = static_cast<int>(b - a);
    displs_[r] = static_cast<int>(a);
  }
  for (auto* v : arrays)
    MPI_Allgatherv(MPI_IN_PLACE, 0, MPI_DATATYPE_NULL, v->data(), counts_.data(), displs_.data(), MPI_DOUBLE,
                   comm_);
}

void DistributedStep::sync_positions_of(Model& m, const std::vector<Index>& particles) {
  ++local_syncs_;
  ParticleStore& p = m.particles;
  std::vector<double>* arrays[2] = {&p.x, &p.y};
  gather_of(particles, arrays, 2);
}

void DistributedStep::sync_positions(Model& m) {
  const double t0 = MPI_Wtime();
  gather_owned({&m.particles.x, &m.particles.y});
  seconds_rebuild_sync_ += MPI_Wtime() - t0;
  ++rebuild_syncs_;
}

void DistributedStep::sync_positions_of_pairs(Model& m, const std::vector<Index>& particles) {
  ++position_syncs_;
  ParticleStore& p = m.particles;
  std::vector<double>* arrays[2] = {&p.x, &p.y};
  gather_of(particles, arrays, 2);
}

void DistributedStep::sync_state_of(Model& m, const std::vector<Index>& particles) {
  ++subset_syncs_;
  ParticleStore& p = m.particles;
  std::vector<double>* arrays[6] = {&p.x, &p.y, &p.vx, &p.vy, &p.fx, &p.fy};
  gather_of(particles, arrays, 6);
}

void DistributedStep::gather_of(const std::vector<Index>& particles, std::vector<double>* const* arrays, int count) {
  if (particles.empty()) return;  // (the same list on every rank: none calls the collective)
  const double t0 = MPI_Wtime();
  // Ascending, so each rank's owned ones are one stretch of the list (ranks own ascending ranges).
  const auto m = static_cast<std::size_t>(count);
  std::vector<double>& all = positions_of_;
  all.resize(m * particles.size());
  std::size_t at = 0;
  for (int r = 0; r < size_; ++r) {
    const auto b = static_cast<Index>(std::min(n_, block_start_[r + 1] * sum_block));
    const std::size_t from = at;
    while (at < particles.size() && particles[at] < b) ++at;
    counts_[r] = static_cast<int>(m * (at - from));
    displs_[r] = static_cast<int>(m * from);
  }
  const auto q0 = static_cast<std::size_t>(displs_[rank_]) / m, q1 = q0 + static_cast<std::size_t>(counts_[rank_]) / m;
  for (std::size_t q = q0; q < q1; ++q)
    for (std::size_t a = 0; a < m; ++a) all[m * q + a] = (*arrays[a])[particles[q]];
  MPI_Allgatherv(MPI_IN_PLACE, 0, MPI_DATATYPE_NULL, all.data(), counts_.data(), displs_.data(), MPI_DOUBLE, comm_);
  for (std::size_t q = 0; q < particles.size(); ++q)
    for (std::size_t a = 0; a < m; ++a) (*arrays[a])[particles[q]] = all[m * q + a];
  seconds_subset_ += MPI_Wtime() - t0;
}

void DistributedStep::sync_full_state(Model& m) {
  const double t0 = MPI_Wtime();
  ParticleStore& p = m.particles;
  gather_owned({&p.x, &p.y, &p.vx, &p.vy, &p.fx, &p.fy});
  if (m.dem.params.on) gather_owned({&p.theta, &p.omega, &p.torque});
  seconds_sync_ += MPI_Wtime() - t0;
  ++syncs_;
}

// Each pair's spring from the owner of its first particle (which evaluated it: the pair touches
// its particle), each wall contact's from its particle's owner: every rank packs its own in
// list order, one MPI_Allgatherv, and every rank reads each value from its owner's stretch in
// the same order. (The lists are the same on every rank.)
void DistributedStep::sync_dem_history(PairList& pl, std::vector<WallCandidates>& walls) {
  const double t0 = MPI_Wtime();
  std::fill(counts_.begin(), counts_.end(), 0);
  for (std::size_t q = 0; q < pl.size(); ++q) ++counts_[owner(pl.i[q])];
  for (const WallCandidates& c : walls)
    for (const Index i : c.particle) ++counts_[owner(i)];
  int total = 0;
  for (int r = 0; r < size_; ++r) {
    displs_[r] = total;
    total += counts_[r];
  }
  history_.resize(static_cast<std::size_t>(total));
  double* mine_out = history_.data() + displs_[rank_];
  for (std::size_t q = 0; q < pl.size(); ++q)
    if (owner(pl.i[q]) == rank_) *mine_out++ = pl.friction[q];
  for (const WallCandidates& c : walls)
    for (std::size_t s = 0; s < c.particle.size(); ++s)
      if (owner(c.particle[s]) == rank_) *mine_out++ = c.friction[s];
  MPI_Allgatherv(MPI_IN_PLACE, 0, MPI_DATATYPE_NULL, history_.data(), counts_.data(), displs_.data(), MPI_DOUBLE,
                 comm_);
  std::vector<int>& at = displs_;  // (each owner's next value)
  for (std::size_t q = 0; q < pl.size(); ++q) pl.friction[q] = history_[static_cast<std::size_t>(at[owner(pl.i[q])]++)];
  for (WallCandidates& c : walls)
    for (std::size_t s = 0; s < c.particle.size(); ++s)
      c.friction[s] = history_[static_cast<std::size_t>(at[owner(c.particle[s])]++)];
  seconds_sync_ += MPI_Wtime() - t0;
}

// The bonds touching the owned range, in model order: one pass of two compares a bond (after
// which breaks only drop bonds from it, drop_broken_bonds).
void DistributedStep::select_bonds(const BondList& b) {
  const double t0 = MPI_Wtime();
  bond_of_.clear();
  const Index lo = static_cast<Index>(k0_), hi = static_cast<Index>(k1_);
  for (std::size_t q = 0; q < b.size(); ++q)
    if ((b.i[q] >= lo && b.i[q] < hi) || (b.j[q] >= lo && b.j[q] < hi)) bond_of_.push_back(q);
  const std::size_t n = bond_of_.size();
  bonds_.stiffness = b.stiffness;  // the arrays keep their capacity: a reselection faults no new pages
  bonds_.i.resize(n); bonds_.j.resize(n); bonds_.image_x.resize(n); bonds_.image_y.resize(n);
  bonds_.r0.resize(n); bonds_.k_class.resize(n); bonds_.r_cut.resize(n);
  for (std::size_t t = 0; t < n; ++t) {
    const std::size_t q = bond_of_[t];
    bonds_.i[t] = b.i[q]; bonds_.j[t] = b.j[q]; bonds_.image_x[t] = b.image_x[q]; bonds_.image_y[t] = b.image_y[q];
    bonds_.r0[t] = b.r0[q]; bonds_.k_class[t] = b.k_class[q]; bonds_.r_cut[t] = b.r_cut[q];
  }
  bonds_.stamp = bonds_.ends_stamp = new_stamp();  // a new layout: the partition and shared values too
  bond_stamp_ = b.stamp;
  note_breakable(b);
  seconds_select_ += MPI_Wtime() - t0;
  ++selects_;
}

// Whether any bond of the model can break (a finite r_cut): the same answer on every rank (the
// list is replicated), so when none can, all skip the pass's exchange of breaks alike.
void DistributedStep::note_breakable(const BondList& b) {
  breakable_ = false;
  for (std::size_t q = 0; q < b.size() && !breakable_; ++q) breakable_ = b.alive(q) && std::isfinite(b.r_cut[q]);
  bond_ends_stamp_ = b.ends_stamp;
}

// Likewise for the DEM's strength criterion (a finite tensile or shear strength).
static bool dem_can_break(const DemBonds& d) {
  for (std::size_t q = 0; q < d.size(); ++q)
    if (std::isfinite(d.tensile[q] + d.shear[q])) return true;
  return false;
}

// A rebuild wraps positions into a periodic box and moves the bonds' images with them, in place
// (the list's stamp stays): the selection takes its bonds' images again.
void DistributedStep::refresh_bond_images(const BondList& b) {
  for (std::size_t t = 0; t < bond_of_.size(); ++t) {
    bonds_.image_x[t] = b.image_x[bond_of_[t]];
    bonds_.image_y[t] = b.image_y[bond_of_[t]];
  }
}

// The model marked the bonds `gone` dead (ascending; slots stay where they are until a compaction,
// after which the selection is redone): this rank's selection drops those it held, in one walk.
void DistributedStep::drop_broken_bonds(const std::vector<std::size_t>& gone, const BondList& b) {
  std::size_t g = 0, out = 0;
  for (std::size_t t = 0; t < bond_of_.size(); ++t) {
    const std::size_t q = bond_of_[t];
    while (g < gone.size() && gone[g] < q) ++g;
    if (g < gone.size() && gone[g] == q) continue;
    bond_of_[out] = q;
    bonds_.i[out] = bonds_.i[t]; bonds_.j[out] = bonds_.j[t];
    bonds_.image_x[out] = bonds_.image_x[t]; bonds_.image_y[out] = bonds_.image_y[t];
    bonds_.r0[out] = bonds_.r0[t]; bonds_.k_class[out] = bonds_.k_class[t]; bonds_.r_cut[out] = bonds_.r_cut[t];
    ++out;
  }
  bond_of_.resize(out);
  bonds_.i.resize(out); bonds_.j.resize(out); bonds_.image_x.resize(out); bonds_.image_y.resize(out);
  bonds_.r0.resize(out); bonds_.k_class.resize(out); bonds_.r_cut.resize(out);
  bonds_.stamp = bonds_.ends_stamp = new_stamp();  // a new layout: the partition and shared values too
  bond_stamp_ = b.stamp;
  note_breakable(b);
}

// The pairs [from, end) of the model's list touching the owned range, appended (from 0 after a
// rebuild; later only the contacts of broken bonds join the list, at its end).
void DistributedStep::select_pairs(const PairList& pl, std::size_t from) {
  if (from == 0) {
    pairs_.clear();
    pair_of_.clear();
  }
  const Index lo = static_cast<Index>(k0_), hi = static_cast<Index>(k1_);
  for (std::size_t q = from; q < pl.size(); ++q)
    if ((pl.i[q] >= lo && pl.i[q] < hi) || (pl.j[q] >= lo && pl.j[q] < hi)) {
      pairs_.add(pl.i[q], pl.j[q], pl.image_x[q], pl.image_y[q], pl.r0[q]);
      pair_of_.push_back(q);
    }
  pairs_seen_ = pl.size();
}

// A bond or pair between an owned particle and one of rank r: r needs ours, we need r's. Rank r
// holds the same bond or pair in its selection, so it lists the same two sets the other way round.
void DistributedStep::build_halo() {
  std::vector<std::vector<Index>> send(size_), recv(size_);
  auto note = [&](Index i, Index j) {
    const bool a = mine(i), b = mine(j);
    if (a == b) return;
    const Index here = a ? i : j, there = a ? j : i;
    const int r = owner(there);
    send[r].push_back(here);
    recv[r].push_back(there);
  };
  for (std::size_t t = 0; t < bonds_.size(); ++t) note(bonds_.i[t], bonds_.j[t]);
  for (std::size_t t = 0; t < pairs_.size(); ++t) note(pairs_.i[t], pairs_.j[t]);
  links_.clear();
  ghosts_ = 0;
  for (int r = 0; r < size_; ++r) {
    if (send[r].empty()) continue;
    for (auto* v : {&send[r], &recv[r]}) {
      std::sort(v->begin(), v->end());
      v->erase(std::unique(v->begin(), v->end()), v->end());
    }
    ghosts_ += recv[r].size();
    links_.push_back({r, std::move(send[r]), std::move(recv[r]), {}, {}});
  }
  requests_.resize(2 * links_.size());
}

void DistributedStep::exchange_halo(ParticleStore& p) {
  std::size_t k = 0;
  const std::size_t per = dem_ ? dem_halo_doubles : halo_doubles;
  for (Link& l : links_) {
    l.recv_buf.resize(per * l.recv.size());
    MPI_Irecv(l.recv_buf.data(), static_cast<int>(l.recv_buf.size()), MPI_DOUBLE, l.rank, halo_tag, comm_,
              &requests_[k++]);
  }
  for (Link& l : links_) {
    l.send_buf.resize(per * l.send.size());
    double* s = l.send_buf.data();
    for (const Index i : l.send) {
      *s++ = p.x[i]; *s++ = p.y[i]; *s++ = p.vx[i]; *s++ = p.vy[i];
      if (dem_) { *s++ = p.theta[i]; *s++ = p.omega[i]; }
    }
    MPI_Isend(l.send_buf.data(), static_cast<int>(l.send_buf.size()), MPI_DOUBLE, l.rank, halo_tag, comm_,
              &requests_[k++]);
  }
  MPI_Waitall(static_cast<int>(k), requests_.data(), MPI_STATUSES_IGNORE);
  for (const Link& l : links_) {
    const double* s = l.recv_buf.data();
    for (const Index i : l.recv) {
      p.x[i] = *s++; p.y[i] = *s++; p.vx[i] = *s++; p.vy[i] = *s++;
      if (dem_) { p.theta[i] = *s++; p.omega[i] = *s++; }
    }
  }
}

// Walls push their owned candidates (wall_forces' arithmetic); then every plate member's force and
// every candidate's push reach every rank in one MPI_Allreduce: each slot has one rank's value and
// zeros, so the sum is that value exactly, and every rank adds them up in the serial order.
void DistributedStep::drivers(Model& m, NeighbourList& nl, double time, DemPass* dem, double dt_advance) {
  ParticleStore& p = m.particles;
  std::vector<WallCandidates>& lists = nl.walls();
  std::size_t members = 0, candidates = 0;
  for (const Plate& g : m.plates) members += g.members.size();
  for (std::size_t w = 0; w < m.walls.size(); ++w) candidates += lists[w].particle.size();
  if (members + candidates == 0) {  // (no candidate: no wall pushes, as the serial pass has it)
    for (std::size_t w = 0; w < m.walls.size(); ++w) lists[w].force = {0.0, 0.0};
    return;
  }
  driver_sum_.assign(2 * (members + candidates), 0.0);
  std::size_t o = 2 * members;
  if (dem) {  // the DEM's wall contacts of the owned candidates, their forces in the slots
    DemShare share;
    share.lo = static_cast<Index>(k0_);
    share.hi = static_cast<Index>(k1_);
    share.candidate_forces = driver_sum_.data() + o;
    dem_wall_forces(m, lists, time, dt_advance, *dem, &share);
  } else {  // the walls' pushes of the owned candidates
    for (std::size_t w = 0; w < m.walls.size(); ++w) {
      const Wall& wall = m.walls[w];
      const WallCandidates& c = lists[w];
      for (std::size_t s = 0; s < c.particle.size(); ++s, o += 2) {
        const Index i = c.particle[s];
        if (!mine(i)) continue;
        const double d = wall.distance(p.x[i], p.y[i], time), r = p.radius[i];
        if (d >= r) continue;
        const double push = wall.k * (r - d);
        p.fx[i] += push * wall.normal[0];
        p.fy[i] += push * wall.normal[1];
        driver_sum_[o] = push * wall.normal[0];
        driver_sum_[o + 1] = push * wall.normal[1];
      }
    }
  }
  o = 0;
  for (const Plate& g : m.plates)
    for (const Index i : g.members) {
      if (mine(i)) { driver_sum_[o] = p.fx[i]; driver_sum_[o + 1] = p.fy[i]; }
      o += 2;
    }
  MPI_Allreduce(MPI_IN_PLACE, driver_sum_.data(), static_cast<int>(driver_sum_.size()), MPI_DOUBLE, MPI_SUM, comm_);
  o = 0;
  for (const Plate& g : m.plates)
    for (const Index i : g.members) {
      if (!mine(i)) { p.fx[i] = driver_sum_[o]; p.fy[i] = driver_sum_[o + 1]; }
      o += 2;
    }
  for (std::size_t w = 0; w < m.walls.size(); ++w) {
    WallCandidates& c = lists[w];
    double sx = 0, sy = 0;
    for (std::size_t s = 0; s < c.particle.size(); ++s, o += 2) {
      sx += driver_sum_[o];
      sy += driver_sum_[o + 1];
    }
    c.force = {sx, sy};
  }
}

// Every rank's reported breaks (my_breaks_: bond index, fracture energy bits) to every rank, in
// sorted_ by bond index; false when there are none. Without `breakable` (the same answer on every
// rank: the bonds are replicated) no rank has any, and nothing is exchanged.
// A split pass's parts by their end times: bonds, breaks, pairs, plates and walls.
void DistributedStep::book_pass(const std::array<double, 5>& t) {
  seconds_bonds_ += t[1] - t[0];
  seconds_breaks_ += t[2] - t[1];
  seconds_pairs_ += t[3] - t[2];
  seconds_drivers_ += t[4] - t[3];
  ++passes_;
}

bool DistributedStep::gather_breaks(bool breakable) {
  sorted_.clear();
  if (!breakable) return false;
  const int mine_n = static_cast<int>(my_breaks_.size());
  MPI_Allgather(&mine_n, 1, MPI_INT, counts_.data(), 1, MPI_INT, comm_);
  int total = 0;
  for (int r = 0; r < size_; ++r) {
    displs_[r] = total;
    total += counts_[r];
  }
  if (total == 0) return false;
  all_breaks_.resize(total);
  MPI_Allgatherv(my_breaks_.data(), mine_n, MPI_UINT64_T, all_breaks_.data(), counts_.data(), displs_.data(),
                 MPI_UINT64_T, comm_);
  for (int k = 0; k < total; k += 2) sorted_.emplace_back(all_breaks_[k], std::bit_cast<double>(all_breaks_[k + 1]));
  std::sort(sorted_.begin(), sorted_.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
  return true;
}

ForcePass DistributedStep::force_pass(Model& m, NeighbourList& nl, double time, double half_step,
                                      BlockFinisher* done, bool want_energy) {
  if (want_energy && done) throw std::logic_error("a split pass's energy with a finisher");
  ParticleStore& p = m.particles;
  PairList& pl = nl.pairs();
  const double t0 = MPI_Wtime();
  const bool rebuilt = nl.builds() != builds_seen_;
  if (rebuilt || pl.size() < pairs_seen_ || nl.pair_orders() != orders_seen_) {  // (reordered: every slot moved)
    builds_seen_ = nl.builds();
    orders_seen_ = nl.pair_orders();
    select_pairs(pl, 0);
    halo_dirty_ = true;
  } else if (pl.size() > pairs_seen_) {
    select_pairs(pl, pairs_seen_);  // contacts of bonds broken outside a pass (Simulation::break_bond)
  }
  if (m.bonds.stamp != bond_stamp_) {
    select_bonds(m.bonds);
    if (m.dem.params.on) dem_breakable_ = dem_can_break(m.dem.bonds);
    halo_dirty_ = true;
  } else if (rebuilt) {
    refresh_bond_images(m.bonds);
  }
  if (m.bonds.ends_stamp != bond_ends_stamp_) note_breakable(m.bonds);  // r_cut edited in place
  if (halo_dirty_) {
    build_halo();
    halo_dirty_ = false;
  }
  dem_ = m.dem.params.on;
  exchange_halo(p);
  const double t1 = MPI_Wtime();
  seconds_halo_ += t1 - t0;
  if (dem_) return dem_force_pass(m, nl, time, half_step, want_energy);
  to_break_.clear();
  if (done) {  // nothing can break, and the finisher has reset the forces
    bond_forces_finishing(m, bonds_, *done);
    seconds_bonds_ += MPI_Wtime() - t1;
    ++passes_;
    ++chained_passes_;
    return {};
  }
  body_forces(m, k0_, k1_);
  if (want_energy) energy_blocks_.assign(4 * block_count(n_), 0.0);
  const EnergyBook book{energy_blocks_.data(), k0_, k1_};  // (this rank's particles' items)
  bond_forces(m, bonds_, to_break_, true, want_energy ? &book : nullptr);
  // Each break once, by the owner of the bond's first end, with its fracture energy (both ends
  // are current here: the other is owned or a ghost).
  my_breaks_.clear();
  for (const std::size_t t : to_break_)
    if (mine(bonds_.i[t])) {
      const std::size_t q = bond_of_[t];
      my_breaks_.push_back(q);
      my_breaks_.push_back(std::bit_cast<std::uint64_t>(broken_bond_fracture(m, q, half_step)));
    }
  const double t2 = MPI_Wtime();
  ForcePass out;
  if (gather_breaks(breakable_)) {  // (else no rank has a break to report: one synchronisation a step fewer)
    gone_.clear();
    for (const auto& [q, fracture] : sorted_) {  // retire_broken_bonds, in bond order, everywhere
      out.fracture += fracture;
      note_broken_bond(m, pl, q);
      ++out.broken;
      gone_.push_back(q);
    }
    // Marked dead in place and compacted when a sixteenth is dead, as retire_broken_bonds does (the
    // same list, slot for slot, as the serial run's: its checkpoints hold the dead slots).
    const std::size_t slots = m.bonds.size();
    for (const std::size_t q : gone_) m.bonds.kill(q);
    if (m.bonds.dead() * 16 > m.bonds.size()) m.bonds.compact();
    if (m.bonds.size() == slots) drop_broken_bonds(gone_, m.bonds);  // else reselected at the next pass
    select_pairs(pl, pairs_seen_);  // the broken bonds' contacts: their ends are in the halo already
  }
  const double t3 = MPI_Wtime();
  pair_forces(m, pairs_);
  const double t4 = MPI_Wtime();
  drivers(m, nl, time);
  if (want_energy) {  // the pairs' and the owned wall contacts', then every block's, in block order
    potential_blocks(m, &pairs_, m.walls.empty() ? nullptr : &nl.walls(), time, book);
    gather_blocks(energy_blocks_, 4);
    out.potential = potential_total(energy_blocks_);
  }
  const double t5 = MPI_Wtime();
  book_pass({t1, t2, t3, t4, t5});
  return out;
}

// The DEM's pass for the owned particles in the serial pass's order (compute_forces): the
// parallel bonds' shear and bending, their failures retired on every rank alike, the bonds'
// normal springs, then the contacts' and the walls' springs. Each failure's fracture energy and
// each spring's heat is booked by one rank and added up in the serial order.
ForcePass DistributedStep::dem_force_pass(Model& m, NeighbourList& nl, double time, double half_step,
                                          bool want_energy) {
  PairList& pl = nl.pairs();
  const double t1 = MPI_Wtime();
  body_forces(m, k0_, k1_);
  DemPass& dp = dem_pass_;
  dp.fracture = dp.heat = 0;
  dp.broken = 0;
  // The energy of the items of this rank's particles, booked per sum block as the serial pass books
  // it (compute_forces), the blocks gathered at the end.
  if (want_energy) energy_blocks_.assign(4 * block_count(n_), 0.0);
  const EnergyBook book{energy_blocks_.data(), k0_, k1_};
  dp.book = want_energy ? &book : nullptr;
  dem_breaks_.clear();
  DemShare share;
  share.bonds = &bond_of_;
  share.pairs = &pair_of_;
  share.lo = static_cast<Index>(k0_);
  share.hi = static_cast<Index>(k1_);
  share.breaks = &dem_breaks_;
  dem_bond_forces(m, pl, true, half_step, dp, &share);
  // Each failure once, by the owner of the bond's first end, with its fracture energy from the
  // bond as it stands before any leaves the list (as the serial pass takes it).
  my_breaks_.clear();
  for (const std::size_t q : dem_breaks_)
    if (mine(m.bonds.i[q])) {
      my_breaks_.push_back(q);
      my_breaks_.push_back(std::bit_cast<std::uint64_t>(dem_break_fracture(m, q, half_step)));
    }
  const double t2 = MPI_Wtime();
  ForcePass out;
  if (gather_breaks(dem_breakable_)) {
    // Descending, as the serial pass retires them (each swap-remove keeps the lower indices).
    for (auto b = sorted_.rbegin(); b != sorted_.rend(); ++b) {
      out.fracture += b->second;
      dem_retire_bond(m, pl, b->first);
      ++out.broken;
    }
    select_bonds(m.bonds);
    dem_breakable_ = dem_can_break(m.dem.bonds);
    halo_dirty_ = true;             // (this pass's ghosts already hold every end)
    select_pairs(pl, pairs_seen_);  // the failed bonds' contacts
  }
  const double t3 = MPI_Wtime();
  to_break_.clear();
  bond_forces(m, bonds_, to_break_, true, dp.book);  // normal springs (r_cut infinite: none breaks)
  dem_heat_blocks(m, dp);
  dem_contact_forces(m, pl, 2.0 * half_step, dp, &share);
  const double t4 = MPI_Wtime();
  drivers(m, nl, time, &dp, 2.0 * half_step);
  gather_blocks(dp.heat_blocks, 1);
  out.heat = dem_heat_total(dp.heat_blocks);
  if (want_energy) {
    gather_blocks(energy_blocks_, 4);
    out.potential = potential_total(energy_blocks_);
  }
  dp.book = nullptr;  // (the book is this pass's)
  const double t5 = MPI_Wtime();
  book_pass({t1, t2, t3, t4, t5});
  return out;
}

std::string DistributedStep::report() const {
  SharedFriction fs = shares_;  // the shares dropped at renumberings, and the present one
  if (friction_) fs.add(*friction_);
  const std::size_t sent = [&] {
    std::size_t s = 0;
    for (const Link& l : links_) s += l.send.size();
    return s;
  }();
  rusage use{};  // (each rank's peak resident memory: every rank holds the whole model)
  getrusage(RUSAGE_SELF, &use);
  constexpr int per_rank = 15;
  const double per_pass = 1e3 / static_cast<double>(std::max<std::int64_t>(1, passes_));
  const double mine[per_rank] = {static_cast<double>(k1_ - k0_), static_cast<double>(bonds_.size()),
                                 static_cast<double>(pairs_.size()), static_cast<double>(ghosts_),
                                 static_cast<double>(sent), static_cast<double>(links_.size()),
                                 static_cast<double>(last_block() - first_block()),
                                 1e3 * (seconds_halo_ + seconds_bonds_) / static_cast<double>(std::max<std::int64_t>(1, passes_)),
                                 static_cast<double>(use.ru_maxrss) * 1024.0,
                                 // (a shared friction solve's time in its messages, waits included:
                                 // the rank that waits least is the one the others wait for)
                                 1e3 * fs.seconds / static_cast<double>(std::max<std::int64_t>(1, passes_)),
                                 per_pass * friction_times_[0], per_pass * friction_times_[1], per_pass * friction_times_[2],
                                 per_pass * friction_times_[3], per_pass * friction_times_[4]};
  std::vector<double> all(per_rank * static_cast<std::size_t>(size_));
  MPI_Gather(mine, per_rank, MPI_DOUBLE, all.data(), per_rank, MPI_DOUBLE, 0, comm_);
  if (rank_ != 0) return {};
  std::string per;
  for (int r = 0; r < size_; ++r) {
    const double* a = &all[per_rank * static_cast<std::size_t>(r)];
    per += fmt::format("{}{:.0f} ({:.0f} blocks) / {:.0f} / {:.0f} / {:.0f} in, {:.0f} out from {:.0f} ranks, "
                       "{:.3f} ms a pass (halo and bonds){}{}, peak memory {:.1f} MB",
                       r ? "; " : "", a[0], a[6], a[1], a[2], a[3], a[4], a[5], a[7],
                       fs.plans > 0 ? fmt::format(", {:.3f} ms in the friction share's messages", a[9]) : std::string(),
                       a[10] + a[11] + a[12] + a[13] + a[14] > 0
                           ? fmt::format(", friction {:.3f} / {:.3f} / {:.3f} / {:.3f} / {:.3f} ms a pass (contact build / "
                                         "first pass / sweeps / classification / write-back, messages included)",
                                         a[10], a[11], a[12], a[13], a[14])
                           : std::string(),
                       a[8] / 1e6);
  }
  const double n = static_cast<double>(std::max<std::int64_t>(1, passes_));
  const double blocks = static_cast<double>(block_count(n_));
  const std::int64_t partial_syncs = subset_syncs_ + local_syncs_ + position_syncs_;
  return fmt::format(
      "lsm: mpi: {} ranks, each integrating a range of whole sum blocks; owned particles (blocks) / bonds / "
      "pairs evaluated / ghosts per rank at the end: {}; per step and rank: halo {:.1f} kB in ({} bytes a "
      "ghost), block partials at most {:.1f} kB in (8 doubles a block); rank 0 wall clock per pass: "
      "{:.3f} ms halo, {:.3f} ms bonds, {:.3f} ms breaks (with the wait for the others), {:.3f} ms pairs, "
      "{:.3f} ms plates and walls ({} passes, {} chained; {} selections of its bonds, {:.1f} ms each; {} full-state "
      "syncs, {:.2f} ms each; {} partial syncs (some particles' positions or state), {:.3f} ms each; "
      "{} rebuilds' syncs (every position), {:.3f} ms each; "
      "{} renumberings of the particles, each a migration between the ranks)",
      size_, per, 8.0 * (dem_ ? dem_halo_doubles : halo_doubles) * static_cast<double>(ghosts_) / 1e3,
      8 * (dem_ ? dem_halo_doubles : halo_doubles),
      64.0 * (blocks - static_cast<double>(last_block() - first_block())) / 1e3, 1e3 * seconds_halo_ / n,
      1e3 * seconds_bonds_ / n, 1e3 * seconds_breaks_ / n, 1e3 * seconds_pairs_ / n, 1e3 * seconds_drivers_ / n,
      passes_, chained_passes_, selects_, 1e3 * seconds_select_ / static_cast<double>(std::max<std::int64_t>(1, selects_)), syncs_,
      1e3 * seconds_sync_ / static_cast<double>(std::max<std::int64_t>(1, syncs_)), partial_syncs,
      1e3 * seconds_subset_ / static_cast<double>(std::max<std::int64_t>(1, partial_syncs)), rebuild_syncs_,
      1e3 * seconds_rebuild_sync_ / static_cast<double>(std::max<std::int64_t>(1, rebuild_syncs_)), migrations_) +
      (friction_ || shares_.plans > 0
           ? fmt::format("; friction solve shared: {:.3f} ms a pass in its messages ({} point-to-point, "
                         "{:.1f} kB a pass sent; {} particles needed from other ranks), "
                         "{:.3f} ms in contact gathers (with their messages), {} plans ({} replicated: "
                         "every rank solved all), {:.2f} ms each; "
                         "{} of {} contact builds tried from the positions the rank holds kept the contacts, "
                         "{} gathers of the pairs' positions",
                         1e3 * fs.seconds / n, fs.messages, fs.bytes_sent / n / 1e3,
                         friction_ ? friction_->needed().size() : 0, 1e3 * fs.seconds_gather / n,
                         fs.plans, fs.plans_replicated, 1e3 * fs.seconds_plan / static_cast<double>(std::max<std::int64_t>(1, fs.plans)),
                         local_kept_, local_syncs_, position_syncs_)
           : std::string());
}

}  // namespace lsm::parallel
