#include "lsm/parallel/mpi_forces.hpp"

#include <algorithm>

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
}  // namespace

SplitForces::SplitForces(MPI_Comm comm, const Box& box, double ghost_width)
    : comm_(comm), rank_(comm_rank(comm)), size_(comm_size(comm)),
      decomp_(box, comm_size(comm), ghost_width) {}

// Every rank computes every particle's owner from the same positions, so they agree without
// messages; a particle that crossed into another sub-domain (migration) changes owner here.
void SplitForces::assign_owners(const ParticleStore& p) {
  const std::size_t n = p.size();
  owner_.resize(n);
  for (std::size_t k = 0; k < n; ++k) owner_[k] = decomp_.owner(p.x[k], p.y[k]);
  counts_.assign(size_, 0);
  for (std::size_t k = 0; k < n; ++k) counts_[owner_[k]] += 2;
  displs_.assign(size_, 0);
  for (int r = 1; r < size_; ++r) displs_[r] = displs_[r - 1] + counts_[r - 1];
  by_rank_.resize(n);
  std::vector<std::size_t> fill(size_);
  for (int r = 0; r < size_; ++r) fill[r] = static_cast<std::size_t>(displs_[r] / 2);
  for (std::size_t k = 0; k < n; ++k) by_rank_[fill[owner_[k]]++] = static_cast<Index>(k);
  const auto first = by_rank_.begin() + displs_[rank_] / 2;
  owned_.assign(first, first + counts_[rank_] / 2);
  bond_stamp_ = pair_stamp_ = 0;  // the shares change with the owners
}

void SplitForces::select_bonds(const BondList& b) {
  bonds_ = BondList{};
  bonds_.stiffness = b.stiffness;
  bond_of_.clear();
  for (std::size_t q = 0; q < b.size(); ++q) {
    if (owner_[b.i[q]] != rank_ && owner_[b.j[q]] != rank_) continue;
    bonds_.i.push_back(b.i[q]); bonds_.j.push_back(b.j[q]);
    bonds_.image_x.push_back(b.image_x[q]); bonds_.image_y.push_back(b.image_y[q]);
    bonds_.r0.push_back(b.r0[q]); bonds_.k_class.push_back(b.k_class[q]); bonds_.r_cut.push_back(b.r_cut[q]);
    bond_of_.push_back(q);
  }
  bonds_.stamp = new_stamp();
  bond_stamp_ = b.stamp;
}

void SplitForces::select_pairs(const PairList& pl) {
  pairs_.clear();
  for (std::size_t q = 0; q < pl.size(); ++q) {
    if (owner_[pl.i[q]] != rank_ && owner_[pl.j[q]] != rank_) continue;
    pairs_.i.push_back(pl.i[q]); pairs_.j.push_back(pl.j[q]);
    pairs_.image_x.push_back(pl.image_x[q]); pairs_.image_y.push_back(pl.image_y[q]);
    pairs_.r0.push_back(pl.r0[q]);
  }
  pairs_.stamp = new_stamp();
  pair_stamp_ = pl.stamp;
}

ForcePass SplitForces::operator()(Model& m, NeighbourList& nl, double time, double half_step) {
  ParticleStore& p = m.particles;
  if (nl.builds() != builds_seen_ || owner_.size() != p.size()) {
    assign_owners(p);
    builds_seen_ = nl.builds();
  }
  const double t0 = MPI_Wtime();
  if (m.bonds.stamp != bond_stamp_) {
    select_bonds(m.bonds);
    ++selects_;
  }
  const double tb = MPI_Wtime();
  body_forces(m);
  ForcePass out;
  to_break_.clear();
  bond_forces(m, bonds_, to_break_, false, true);
  // The breaks, each reported once (by the rank owning the bond's first end), in bond order.
  my_breaks_.clear();
  for (const std::size_t t : to_break_)
    if (owner_[bonds_.i[t]] == rank_) my_breaks_.push_back(bond_of_[t]);
  int mine = static_cast<int>(my_breaks_.size()), total = 0;
  const double t1 = MPI_Wtime();
  seconds_select_ += tb - t0;
  MPI_Allreduce(&mine, &total, 1, MPI_INT, MPI_SUM, comm_);
  all_breaks_.clear();
  if (total > 0) {
    break_counts_.assign(size_, 0);
    MPI_Allgather(&mine, 1, MPI_INT, break_counts_.data(), 1, MPI_INT, comm_);
    break_displs_.assign(size_, 0);
    for (int r = 1; r < size_; ++r) break_displs_[r] = break_displs_[r - 1] + break_counts_[r - 1];
    breaks_in_.resize(total);
    MPI_Allgatherv(my_breaks_.data(), mine, MPI_UINT64_T, breaks_in_.data(), break_counts_.data(),
                   break_displs_.data(), MPI_UINT64_T, comm_);
    all_breaks_.assign(breaks_in_.begin(), breaks_in_.end());
    std::sort(all_breaks_.begin(), all_breaks_.end());
    retire_broken_bonds(m, nl.pairs(), all_breaks_, half_step, out);  // as the serial pass, everywhere
  }
  if (nl.pairs().stamp != pair_stamp_) select_pairs(nl.pairs());
  pair_forces(m, pairs_, false);
  // Everyone's owned forces to everyone (the serial bits: each was summed in the serial order).
  send_.resize(2 * owned_.size());
  for (std::size_t a = 0; a < owned_.size(); ++a) {
    send_[2 * a] = p.fx[owned_[a]];
    send_[2 * a + 1] = p.fy[owned_[a]];
  }
  recv_.resize(2 * p.size());
  const double t2 = MPI_Wtime();
  MPI_Allgatherv(send_.data(), static_cast<int>(send_.size()), MPI_DOUBLE, recv_.data(), counts_.data(),
                 displs_.data(), MPI_DOUBLE, comm_);
  for (std::size_t a = 0; a < by_rank_.size(); ++a) {
    p.fx[by_rank_[a]] = recv_[2 * a];
    p.fy[by_rank_[a]] = recv_[2 * a + 1];
  }
  const double t3 = MPI_Wtime();
  if (!m.walls.empty()) wall_forces(m, nl.walls(), time);
  seconds_compute_ += (t1 - tb) + (MPI_Wtime() - t3);
  seconds_exchange_ += (t3 - t2);
  seconds_breaks_ += (t2 - t1);
  ++passes_;
  return out;
}

std::string SplitForces::report(std::size_t particles) const {
  const long long mine[3] = {static_cast<long long>(owned_.size()), static_cast<long long>(bonds_.size()),
                             static_cast<long long>(pairs_.size())};
  std::vector<long long> all(3 * static_cast<std::size_t>(size_));
  MPI_Gather(mine, 3, MPI_LONG_LONG, all.data(), 3, MPI_LONG_LONG, 0, comm_);
  if (rank_ != 0) return {};
  std::string per;
  for (int r = 0; r < size_; ++r)
    per += fmt::format("{}{} / {} / {}", r ? ", " : "", all[3 * r], all[3 * r + 1], all[3 * r + 2]);
  const double n = static_cast<double>(particles);
  return fmt::format("lsm: mpi: {} ranks on a {} x {} grid; owned particles / bonds / pairs evaluated "
                     "per rank at the end: {}; force exchange per step and rank: {:.1f} kB in, {:.1f} kB out "
                     "(16 bytes a particle); rank 0 wall clock per split pass: {:.2f} ms bonds and walls, {:.2f} ms "
                     "breaks and pairs (with the wait for the others), {:.2f} ms force exchange ({} passes; "
                     "{} selections of its bonds, {:.1f} ms each)",
                     size_, decomp_.shape().px, decomp_.shape().py, per, 16.0 * n * (size_ - 1) / size_ / 1e3,
                     16.0 * n / size_ * (size_ - 1) / 1e3, 1e3 * seconds_compute_ / std::max<std::int64_t>(1, passes_),
                     1e3 * seconds_breaks_ / std::max<std::int64_t>(1, passes_),
                     1e3 * seconds_exchange_ / std::max<std::int64_t>(1, passes_), passes_, selects_,
                     1e3 * seconds_select_ / std::max<std::int64_t>(1, selects_));
}

}  // namespace lsm::parallel
