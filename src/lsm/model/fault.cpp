#include "lsm/model/fault.hpp"

#include <algorithm>
#include <cmath>
#include <fmt/format.h>
#include <numbers>
#include <numeric>

#include "lsm/core/error.hpp"
#include "lsm/core/random.hpp"
#include "lsm/model/build.hpp"
#include "lsm/model/lattice.hpp"

namespace lsm {

double FaultProfile::height(double x) const {
  double h = 0;
  for (std::size_t n = 0; n < amplitude.size(); ++n) h += amplitude[n] * std::sin(wavenumber[n] * x + phase[n]);
  return h;
}

double FaultProfile::rms() const {
  double s = 0;
  for (double a : amplitude) s += 0.5 * a * a;
  return std::sqrt(s);
}

FaultProfile make_fault_profile(const FaultConfig& f, const Box& box, std::uint64_t seed) {
  constexpr double two_pi = 2.0 * std::numbers::pi;
  FaultProfile p;
  p.length = box.length[0];
  p.y0 = f.y0.value_or(box.lo[1] + 0.5 * box.length[1]);
  const double L = p.length;
  if (f.profile == FaultProfileKind::sinusoids) {
    for (std::size_t q = 0; q < f.modes.size(); ++q) {
      const FaultMode& mode = f.modes[q];
      const double per_box = L / mode.wavelength, n = std::round(per_box);
      if (n < 1 || std::abs(per_box - n) > 1e-6 * per_box)
        throw InputError(fmt::format("fault.mode[{}].wavelength: the box length {} must be a whole "
                                     "number of wavelengths, got {} ({:.6g} per box)",
                                     q, L, mode.wavelength, per_box));
      p.amplitude.push_back(mode.amplitude);
      p.wavenumber.push_back(two_pi * n / L);  // exactly periodic even when the key is rounded
      p.phase.push_back(mode.phase_deg * std::numbers::pi / 180.0);
    }
  } else if (f.profile == FaultProfileKind::self_affine && f.rms > 0) {
    const double longest = f.max_wavelength.value_or(L);
    const auto n_min = static_cast<long>(std::max(1.0, std::ceil(L / longest - 1e-9)));
    const auto n_max = static_cast<long>(std::floor(L / f.min_wavelength + 1e-9));
    if (n_max < n_min)
      throw InputError(fmt::format("fault.min_wavelength: no wavelength L/n of the box (L = {}) lies "
                                   "between {} and {}", L, f.min_wavelength, longest));
    double sum_a2 = 0;
    for (long n = n_min; n <= n_max; ++n) {
      const double k = two_pi * static_cast<double>(n) / L, a = std::pow(k, -(0.5 + f.hurst));
      p.amplitude.push_back(a);
      p.wavenumber.push_back(k);
      p.phase.push_back(two_pi * uniform_open(seed, RandomStream::fault_phase, static_cast<std::uint64_t>(n)));
      sum_a2 += 0.5 * a * a;
    }
    const double scale = f.rms / std::sqrt(sum_a2);
    for (double& a : p.amplitude) a *= scale;
  }
  return p;
}

FaultProfile fault_profile(const Config& c) {
  Box box;
  if (c.box) {
    box.lo = {(*c.box)[0], (*c.box)[1]};
    box.length = {(*c.box)[2] - (*c.box)[0], (*c.box)[3] - (*c.box)[1]};
  } else if (c.packing) {
    const auto& r = c.packing->region;
    box.lo = {r[0], r[1]};
    box.length = {r[2] - r[0], r[3] - r[1]};
  } else if (c.lattice) {
    box = lattice_box(*c.lattice, true, false);
  } else {
    box = build_model(c).box;  // an imported packing: the box its file gives
  }
  return make_fault_profile(*c.fault, box, c.seed);
}

namespace {

struct Components {  // union-find over particles
  std::vector<Index> parent;
  explicit Components(std::size_t n) : parent(n) { std::iota(parent.begin(), parent.end(), Index{0}); }
  Index root(Index a) {
    while (parent[a] != a) a = parent[a] = parent[parent[a]];
    return a;
  }
  void join(Index a, Index b) { parent[root(a)] = root(b); }
};

}  // namespace

FaultSplit split_at_fault(Model& m, const FaultProfile& profile, double gouge_thickness,
                          const GougeGrains& gouge_grains) {
  ParticleStore& p = m.particles;
  const std::size_t n = p.size();
  const double half = 0.5 * gouge_thickness;
  FaultSplit out;
  for (std::size_t k = 0; k < n; ++k) {
    const double d = p.y[k] - profile.interface_y(p.x[k]);
    p.tags[k] &= ~fault_tags;
    p.tags[k] |= gouge_thickness > 0 && std::abs(d) <= half ? tag_gouge
                 : d < 0                                    ? tag_lower_block
                                                            : tag_upper_block;
  }
  // A bond stays if both ends are in one block and no point of its segment is across the interface
  // (16 points: a bond can dip through a narrow peak of the profile with both ends on one side).
  const BondList& b = m.bonds;
  std::vector<char> keep(b.size(), 0);
  for (std::size_t q = 0; q < b.size(); ++q) {
    const Index i = b.i[q], j = b.j[q];
    const std::uint32_t block = p.tags[i] & fault_tags;
    if (block == tag_gouge || block != (p.tags[j] & fault_tags)) continue;
    const double dx = p.x[j] - p.x[i] + b.image_x[q] * m.box.length[0];
    const double dy = p.y[j] - p.y[i] + b.image_y[q] * m.box.length[1];
    const double side = block == tag_lower_block ? -1.0 : 1.0;
    bool crosses = false;
    for (int s = 1; s < 16 && !crosses; ++s) {
      const double t = s / 16.0, x = p.x[i] + t * dx, y = p.y[i] + t * dy;
      crosses = side * (y - profile.interface_y(x)) <= 0;
    }
    keep[q] = !crosses;
  }

  // Pieces of a block cut off from its largest piece become loose (gouge) particles.
  Components parts(n);
  for (std::size_t q = 0; q < b.size(); ++q)
    if (keep[q]) parts.join(b.i[q], b.j[q]);
  std::vector<std::int64_t> size(n, 0);
  for (std::size_t k = 0; k < n; ++k) ++size[parts.root(static_cast<Index>(k))];
  for (const std::uint32_t block : {tag_lower_block, tag_upper_block}) {
    Index largest = -1;
    for (std::size_t k = 0; k < n; ++k)
      if ((p.tags[k] & block) && (largest < 0 || size[parts.root(static_cast<Index>(k))] > size[largest]))
        largest = parts.root(static_cast<Index>(k));
    for (std::size_t k = 0; k < n; ++k)
      if ((p.tags[k] & block) && parts.root(static_cast<Index>(k)) != largest) {
        p.tags[k] = (p.tags[k] & ~fault_tags) | tag_gouge;
        ++out.cut_off;
      }
  }

  // Grains of the gouge: cut along the bonds while they are all there; a bond inside the gouge stays
  // for the grains to class (inside one grain, or between two).
  if (gouge_grains) {
    std::vector<char> gouge(n, 0);
    for (std::size_t k = 0; k < n; ++k) gouge[k] = (p.tags[k] & tag_gouge) != 0;
    gouge_grains(m, gouge);
  }

  BondList kept;
  for (std::size_t q = 0; q < b.size(); ++q) {
    const bool in_gouge = (p.tags[b.i[q]] & tag_gouge) && (p.tags[b.j[q]] & tag_gouge);
    if (gouge_grains && in_gouge) {
      kept.add(b.i[q], b.j[q], b.image_x[q], b.image_y[q], b.r0[q], b.k(q), b.r_cut[q]);
      continue;
    }
    if (!keep[q] || (p.tags[b.i[q]] & tag_gouge) || (p.tags[b.j[q]] & tag_gouge)) {
      ++out.bonds_removed;
      continue;
    }
    kept.add(b.i[q], b.j[q], b.image_x[q], b.image_y[q], b.r0[q], b.k(q), b.r_cut[q]);
  }
  m.bonds = std::move(kept);
  for (std::size_t k = 0; k < n; ++k) {
    out.lower += (p.tags[k] & tag_lower_block) != 0;
    out.upper += (p.tags[k] & tag_upper_block) != 0;
    out.gouge += (p.tags[k] & tag_gouge) != 0;
  }
  return out;
}

}  // namespace lsm
