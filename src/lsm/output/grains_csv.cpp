#include "lsm/output/grains_csv.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <numbers>
#include <numeric>
#include <sstream>
#include <string>

namespace lsm {

GrainTracker::GrainTracker(const Model& m) {
  const ParticleStore& p = m.particles;
  std::int32_t top = -1;
  for (std::size_t k = 0; k < p.n_owned; ++k) top = std::max(top, p.grain[k]);
  if (top < 0) return;
  const auto n = static_cast<std::size_t>(top) + 1;
  start_.assign(n + 1, 0);
  for (std::size_t k = 0; k < p.n_owned; ++k)
    if (p.grain[k] >= 0) ++start_[static_cast<std::size_t>(p.grain[k]) + 1];
  for (std::size_t g = 0; g < n; ++g) start_[g + 1] += start_[g];
  member_.resize(start_.back());
  std::vector<std::size_t> at(start_.begin(), start_.end() - 1);
  for (std::size_t k = 0; k < p.n_owned; ++k)
    if (p.grain[k] >= 0) member_[at[static_cast<std::size_t>(p.grain[k])]++] = static_cast<Index>(k);
  // Each grain's members by id, so its sums are the same whatever the model's numbering (a
  // resumed run measures against the model built again, an uninterrupted one against its own,
  // which a rebuild may have renumbered: model/reorder.hpp).
  for (std::size_t g = 0; g < n; ++g)
    std::sort(member_.begin() + static_cast<std::ptrdiff_t>(start_[g]), member_.begin() + static_cast<std::ptrdiff_t>(start_[g + 1]),
              [&](Index a, Index b) { return p.gid[static_cast<std::size_t>(a)] < p.gid[static_cast<std::size_t>(b)]; });
  member_id_.resize(member_.size());
  for (std::size_t a = 0; a < member_.size(); ++a) member_id_[a] = p.gid[static_cast<std::size_t>(member_[a])];
  rx_.resize(member_.size());
  ry_.resize(member_.size());
  state_.size.assign(n, 0);
  state_.x.assign(n, 0);
  state_.y.assign(n, 0);
  state_.angle.assign(n, 0);
  state_.omega.assign(n, 0);
  state_.pieces.assign(n, 1);
  for (std::size_t g = 0; g < n; ++g) {
    offsets(m, g, dx_, dy_);
    double mass = 0, cx = 0, cy = 0;
    for (std::size_t a = start_[g]; a < start_[g + 1]; ++a) {
      const double w = p.mass[member_[a]];
      mass += w, cx += w * dx_[a - start_[g]], cy += w * dy_[a - start_[g]];
    }
    for (std::size_t a = start_[g]; a < start_[g + 1]; ++a) {
      rx_[a] = dx_[a - start_[g]] - cx / mass;
      ry_[a] = dy_[a - start_[g]] - cy / mass;
    }
  }
}

void GrainTracker::offsets(const Model& m, std::size_t g, std::vector<double>& dx, std::vector<double>& dy) const {
  const ParticleStore& p = m.particles;
  const std::size_t n = start_[g + 1] - start_[g];
  dx.resize(n);
  dy.resize(n);
  const Index first = member_[start_[g]];
  for (std::size_t a = 0; a < n; ++a) {
    const Index k = member_[start_[g] + a];
    double ex = p.x[k] - p.x[first], ey = p.y[k] - p.y[first];
    ex += m.box.nearest_image(0, ex) * m.box.length[0];
    ey += m.box.nearest_image(1, ey) * m.box.length[1];
    dx[a] = ex, dy[a] = ey;
  }
}

const GrainState& GrainTracker::measure(const Model& m) {
  const ParticleStore& p = m.particles;
  const std::size_t n = grains();
  // (by global id: a rebuild may have renumbered the particles, model/reorder.hpp; the members keep
  // their order, so the sums do not depend on the numbering)
  for (std::size_t a = 0; a < member_.size(); ++a) member_[a] = p.index_of.at(member_id_[a]);
  for (std::size_t g = 0; g < n; ++g) {
    offsets(m, g, dx_, dy_);
    const std::size_t s0 = start_[g], count = start_[g + 1] - s0;
    double mass = 0, cx = 0, cy = 0, vx = 0, vy = 0;
    for (std::size_t a = 0; a < count; ++a) {
      const Index k = member_[s0 + a];
      const double w = p.mass[k];
      mass += w, cx += w * dx_[a], cy += w * dy_[a], vx += w * p.vx[k], vy += w * p.vy[k];
    }
    cx /= mass, cy /= mass, vx /= mass, vy /= mass;
    double cross = 0, dot = 0, l = 0, inertia = 0;
    for (std::size_t a = 0; a < count; ++a) {
      const Index k = member_[s0 + a];
      const double w = p.mass[k], rx = dx_[a] - cx, ry = dy_[a] - cy;
      cross += w * (rx_[s0 + a] * ry - ry_[s0 + a] * rx);
      dot += w * (rx_[s0 + a] * rx + ry_[s0 + a] * ry);
      l += w * (rx * (p.vy[k] - vy) - ry * (p.vx[k] - vx));
      inertia += w * (rx * rx + ry * ry);
    }
    const Index first = member_[s0];
    state_.size[g] = static_cast<std::int64_t>(count);
    state_.x[g] = p.x[first] + cx;
    state_.y[g] = p.y[first] + cy;
    const double turned = count > 1 ? std::atan2(cross, dot) : 0.0;
    state_.angle[g] += std::remainder(turned - state_.angle[g], 2.0 * std::numbers::pi);
    state_.omega[g] = inertia > 0 ? l / inertia : 0.0;
  }
  // Pieces: union-find over the bonds inside each grain.
  parent_.resize(p.size());
  std::iota(parent_.begin(), parent_.end(), Index{0});
  auto root = [&](Index a) {
    while (parent_[a] != a) a = parent_[a] = parent_[parent_[a]];
    return a;
  };
  const BondList& b = m.bonds;
  for (std::size_t q = 0; q < b.size(); ++q)
    if (b.alive(q) && p.grain[b.i[q]] >= 0 && p.grain[b.i[q]] == p.grain[b.j[q]]) parent_[root(b.i[q])] = root(b.j[q]);
  for (std::size_t g = 0; g < n; ++g) {
    std::int32_t pieces = 0;
    for (std::size_t a = start_[g]; a < start_[g + 1]; ++a) pieces += root(member_[a]) == member_[a];
    state_.pieces[g] = pieces;
  }
  return state_;
}

GrainsCsv::GrainsCsv(const std::filesystem::path& path, const Model& as_built, bool append) : tracker_(as_built) {
  if (!active()) return;
  if (append) {  // the angles at the last sample, to unwrap from
    std::ifstream in(path);
    std::string line;
    std::getline(in, line);
    std::vector<double> angles(tracker_.grains(), 0.0);
    while (std::getline(in, line)) {
      std::vector<double> cells;
      std::stringstream s(line);
      for (std::string cell; std::getline(s, cell, ',');) cells.push_back(std::stod(cell));
      if (cells.size() >= 7 && cells[2] >= 0 && cells[2] < static_cast<double>(angles.size()))
        angles[static_cast<std::size_t>(cells[2])] = cells[6];
    }
    tracker_.set_angles(angles);
  }
  csv_.emplace(path, std::vector<std::string>{"step", "time", "grain", "size", "x", "y", "angle",
                                              "angular_velocity", "pieces"}, append);
}

void GrainsCsv::write(const Model& m, std::int64_t step, double time, double time_scale) {
  if (!csv_) return;
  const GrainState& s = tracker_.measure(m);
  for (std::size_t g = 0; g < tracker_.grains(); ++g)
    csv_->row({static_cast<double>(step), time_scale * time, static_cast<double>(g), static_cast<double>(s.size[g]),
               s.x[g], s.y[g], s.angle[g], s.omega[g] / time_scale, static_cast<double>(s.pieces[g])});
}

void GrainsCsv::flush() {
  if (csv_) csv_->flush();
}

void GrainsCsv::summarise(const Model& m, double time_scale, toml::table& summary) {
  if (!active()) return;
  const GrainState& s = tracker_.measure(m);
  const auto n = static_cast<double>(tracker_.grains());
  // Rotation over the grains of two or more particles: a lone particle of the lattice solid
  // model does not rotate, and its angle of 0 only diluted the figures (118 of gouge.toml's 219).
  double size = 0, turned2 = 0, turned_max = 0, spin2 = 0, several = 0;
  std::int64_t broken = 0;
  for (std::size_t g = 0; g < tracker_.grains(); ++g) {
    size += static_cast<double>(s.size[g]);
    broken += s.pieces[g] > 1;
    if (s.size[g] < 2) continue;
    ++several;
    turned2 += s.angle[g] * s.angle[g];
    turned_max = std::max(turned_max, std::abs(s.angle[g]));
    spin2 += s.omega[g] * s.omega[g];
  }
  summary.insert("grains", static_cast<std::int64_t>(tracker_.grains()));
  summary.insert("grain_size_mean", size / n);
  summary.insert("grains_broken", broken);
  summary.insert("grains_of_several", static_cast<std::int64_t>(several));
  summary.insert("grain_rotation_rms", several > 0 ? std::sqrt(turned2 / several) : 0.0);
  summary.insert("grain_rotation_max", turned_max);
  summary.insert("grain_angular_velocity_rms", several > 0 ? std::sqrt(spin2 / several) / time_scale : 0.0);
}

}  // namespace lsm
