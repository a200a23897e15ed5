#include "lsm/dem/dem_forces.hpp"
#include "lsm/model/build.hpp"

#include <algorithm>
#include <chrono>
#include <limits>
#include <numbers>
#include <optional>
#include <cmath>
#include <fmt/format.h>
#include <random>
#include <set>

#include "lsm/core/error.hpp"
#include "lsm/core/random.hpp"
#include "lsm/model/fault.hpp"
#include "lsm/model/import.hpp"
#include "lsm/model/grains.hpp"
#include "lsm/model/lattice.hpp"
#include "lsm/model/packing.hpp"
#include "lsm/neighbour/neighbour_list.hpp"

namespace lsm {
namespace {

double cut_distance(double r0, double eps_c) {
  return std::isfinite(eps_c) ? r0 * (1.0 + eps_c) : unbreakable;
}

void make_box(Model& m, const Config& c, const std::optional<std::array<double, 4>>& imported_box) {
  const bool px = c.boundary_x == Boundary::periodic, py = c.boundary_y == Boundary::periodic;
  if (c.box) {
    const auto& b = *c.box;
    m.box.lo = {b[0], b[1]};
    m.box.length = {b[2] - b[0], b[3] - b[1]};
    m.box.periodic = {px, py};
  } else if (c.lattice) {
    if ((px || py) && c.lattice->angle_deg != 0.0)
      throw InputError("lattice.angle: a periodic lattice must have angle 0 (give boundary.box "
                       "or make the boundaries free)");
    if (py && c.lattice->ny % 2 != 0)
      throw InputError(fmt::format("lattice.ny: must be even with periodic y, got {}", c.lattice->ny));
    m.box = lattice_box(*c.lattice, px, py);
  } else if (c.packing) {
    const auto& r = c.packing->region;
    m.box.lo = {r[0], r[1]};
    m.box.length = {r[2] - r[0], r[3] - r[1]};
    m.box.periodic = {px, py};
  } else if (c.imported && imported_box && (px || py)) {
    const auto& r = *imported_box;
    m.box.lo = {r[0], r[1]};
    m.box.length = {r[2] - r[0], r[3] - r[1]};
    m.box.periodic = {px, py};
  } else if (px || py) {
    throw InputError(c.imported ? fmt::format("boundary.box: required for a periodic boundary ('{}' gives "
                                              "no BoundingBox)", c.imported->file)
                                : std::string("boundary.box: required for a periodic boundary without a lattice"));
  }
  if (!px && !py && !c.box) {  // free box: the particles' extent, for reference only
    double x0 = INFINITY, y0 = INFINITY, x1 = -INFINITY, y1 = -INFINITY;
    const auto& p = m.particles;
    for (std::size_t k = 0; k < p.size(); ++k) {
      x0 = std::min(x0, p.x[k] - p.radius[k]); x1 = std::max(x1, p.x[k] + p.radius[k]);
      y0 = std::min(y0, p.y[k] - p.radius[k]); y1 = std::max(y1, p.y[k] + p.radius[k]);
    }
    m.box.lo = {x0, y0};
    m.box.length = {x1 - x0, y1 - y0};
  }
}

// Critical strain of the bond between particles a and b: bond.eps_c, or with bond.weibull_shape m
// a Weibull draw of shape m and scale eps_c / Gamma(1 + 1/m) (so its mean is eps_c), by inverse
// CDF from a uniform keyed by the pair's global ids (independent of the order bonds are made in).
// Grains' bond classes use the same draw with their own mean.
double bond_eps_c(const Config& c, GlobalId a, GlobalId b, double mean) {
  if (!c.bond_weibull_shape || !std::isfinite(mean)) return mean;
  const double shape = *c.bond_weibull_shape, scale = mean / std::tgamma(1.0 + 1.0 / shape);
  const double u = uniform_open(c.seed, RandomStream::bond_strength, pair_key(a, b));
  return scale * std::pow(-std::log1p(-u), 1.0 / shape);
}

// A bond resting at the pair's present (nearest-image) distance, as listed and imported bonds do.
void add_bond_at_rest(Model& m, const Config& c, Index i, Index j) {
  const ParticleStore& p = m.particles;
  double dx = p.x[j] - p.x[i], dy = p.y[j] - p.y[i];
  const auto ix = m.box.nearest_image(0, dx), iy = m.box.nearest_image(1, dy);
  dx += ix * m.box.length[0];
  dy += iy * m.box.length[1];
  const double r0 = std::sqrt(dx * dx + dy * dy);
  m.bonds.add(i, j, ix, iy, r0, c.bond_k, cut_distance(r0, bond_eps_c(c, p.gid[i], p.gid[j], c.bond_eps_c)));
}

void wrap_into_box(Model& m) {  // pair searches need positions inside the box on periodic axes
  ParticleStore& p = m.particles;
  for (std::size_t k = 0; k < p.size(); ++k) {
    p.x[k] = m.box.wrap(0, p.x[k]);
    p.y[k] = m.box.wrap(1, p.y[k]);
  }
}

// Bonds a packing's neighbours, each at rest at its present length: every pair whose gap
// r - R_i - R_j is below `gap`, then the pairs with the next-smallest gaps until the mean
// coordination 2 bonds / N reaches `coordination` (pairs further apart than twice the largest
// radius are never bonded). `skip` holds pairs already bonded (by index, first < second).
void bond_neighbours(Model& m, const Config& c, double gap, double coordination,
                     const std::set<std::pair<Index, Index>>& skip = {}) {
  ParticleStore& p = m.particles;
  wrap_into_box(m);
  double rmax = 0;
  for (double r : p.radius) rmax = std::max(rmax, r);
  const double reach = std::max(gap, 0.0) + 2.0 * rmax, search = std::max(reach, 4.0 * rmax);
  // The candidates in one compact array (24 bytes each, where a pair list with its gaps and
  // their order took 43: a random packing's build peaked at 3 times its state), ordered by gap,
  // ties in the order the search found them, as a stable sort of the list did.
  struct Candidate {
    double gap;
    Index i, j;
    std::uint32_t seq;
    std::int8_t ix, iy;
  };
  std::vector<Candidate> near;
  std::size_t count = 0;  // (counted first: the array at its size, not twice it while it grows)
  NeighbourList::for_each_pair_within(p, m.box, search, [&](Index, Index, std::int8_t, std::int8_t) { ++count; });
  near.reserve(count);
  NeighbourList::for_each_pair_within(p, m.box, search, [&](Index i, Index j, std::int8_t ix, std::int8_t iy) {
    const double dx = p.x[j] - p.x[i] + ix * m.box.length[0];
    const double dy = p.y[j] - p.y[i] + iy * m.box.length[1];
    near.push_back({std::sqrt(dx * dx + dy * dy) - p.radius[i] - p.radius[j], i, j,
                    static_cast<std::uint32_t>(near.size()), ix, iy});
  });
  // (a NaN gap, from positions near the largest doubles, would make the order below no order)
  for (const Candidate& q : near)
    if (std::isnan(q.gap))
      throw InputError(fmt::format("packing: particles {} and {} have no finite distance (positions out of range)",
                                   p.gid[q.i], p.gid[q.j]));
  std::sort(near.begin(), near.end(), [](const Candidate& a, const Candidate& b) {
    return a.gap < b.gap || (a.gap == b.gap && a.seq < b.seq);
  });
  const auto wanted = static_cast<std::int64_t>(std::ceil(0.5 * coordination * static_cast<double>(p.size())));
  // The bonds to make, counted by the same rule first (their arrays then made at their size).
  auto bond_pairs = [&](auto&& bond) {
    auto bonds = static_cast<std::int64_t>(m.bonds.size());
    for (const Candidate& q : near) {
      const bool close = q.gap < gap;
      if (!close && bonds >= wanted) break;
      if (!close && q.gap >= 2.0 * rmax) break;
      if (!skip.empty() && skip.contains(std::minmax(q.i, q.j))) continue;
      bond(q);
      ++bonds;
    }
  };
  std::size_t made = 0;
  bond_pairs([&](const Candidate&) { ++made; });
  m.bonds.reserve(m.bonds.size() + made);
  bond_pairs([&](const Candidate& q) {
    const double rest = q.gap + p.radius[q.i] + p.radius[q.j];
    m.bonds.add(q.i, q.j, q.ix, q.iy, rest, c.bond_k, cut_distance(rest, bond_eps_c(c, p.gid[q.i], p.gid[q.j], c.bond_eps_c)));
  });
}

void make_bonds(Model& m, const Config& c, const ImportedPacking* imported) {
  ParticleStore& p = m.particles;
  if (c.packing && c.lattice_bonds) bond_neighbours(m, c, c.packing->bond_gap, c.packing->coordination);
  if (imported) {
    std::set<std::pair<Index, Index>> listed;
    for (const auto& [a, b] : imported->bonds) {
      add_bond_at_rest(m, c, static_cast<Index>(a), static_cast<Index>(b));
      listed.emplace(static_cast<Index>(a), static_cast<Index>(b));
    }
    if (c.imported->bond_gap) bond_neighbours(m, c, *c.imported->bond_gap, 0.0, listed);
  }
  if (c.lattice && c.lattice_bonds) {
    const double s = c.lattice->spacing;
    for (std::size_t k = 0; k < p.size(); ++k) {  // pair search needs positions inside the box
      p.x[k] = m.box.wrap(0, p.x[k]);
      p.y[k] = m.box.wrap(1, p.y[k]);
    }
    // Counted, then added: the bond arrays at their size from the start, and no list of the pairs
    // (a lattice's build peaked at 400 bytes a particle with both, its state being 195).
    const double range = s * (1.0 + 1e-6);
    std::size_t count = 0;
    NeighbourList::for_each_pair_within(p, m.box, range, [&](Index, Index, std::int8_t, std::int8_t) { ++count; });
    m.bonds.reserve(m.bonds.size() + count);
    NeighbourList::for_each_pair_within(p, m.box, range, [&](Index i, Index j, std::int8_t ix, std::int8_t iy) {
      m.bonds.add(i, j, ix, iy, s, c.bond_k, cut_distance(s, bond_eps_c(c, p.gid[i], p.gid[j], c.bond_eps_c)));
    });
  }
  for (std::size_t q = 0; q < c.bonds.size(); ++q) {
    const BondSpec& b = c.bonds[q];
    const auto i = static_cast<Index>(b.i), j = static_cast<Index>(b.j);
    double dx = p.x[j] - p.x[i], dy = p.y[j] - p.y[i];
    const auto ix = m.box.nearest_image(0, dx), iy = m.box.nearest_image(1, dy);
    dx += ix * m.box.length[0];
    dy += iy * m.box.length[1];
    const double r0 = std::sqrt(dx * dx + dy * dy);  // a listed bond rests at its initial length
    const double k = b.k.value_or(c.bond_k), eps = b.eps_c.value_or(bond_eps_c(c, p.gid[i], p.gid[j], c.bond_eps_c));
    if (!(k > 0)) throw InputError(fmt::format("bond[{}].k: must be > 0, got {}", q, k));
    if (!(eps > 0)) throw InputError(fmt::format("bond[{}].eps_c: must be > 0, got {}", q, eps));
    m.bonds.add(i, j, ix, iy, r0, k, cut_distance(r0, eps));
  }
  const bool gouge_grains = c.grains && c.grains->fill == GrainFill::gouge;
  if (c.fault) {
    GougeGrains hook;
    if (gouge_grains)
      hook = [&](Model& model, const std::vector<char>& gouge) { make_grains(model, gouge, *c.grains, c.seed); };
    split_at_fault(m, make_fault_profile(*c.fault, m.box, c.seed), c.fault->gouge_thickness, hook);
  }
  if (c.grains) {
    const GrainConfig& g = *c.grains;
    if (g.fill == GrainFill::block) {
      std::vector<char> eligible(p.size(), 0);
      for (std::size_t k = 0; k < p.size(); ++k) {
        const bool inside = !g.region || (p.x[k] >= (*g.region)[0] && p.x[k] <= (*g.region)[2] &&
                                          p.y[k] >= (*g.region)[1] && p.y[k] <= (*g.region)[3]);
        eligible[k] = inside && !(p.tags[k] & tag_gouge);
      }
      make_grains(m, eligible, g, c.seed);
    }
    set_grain_bonds(m, g, c.bond_k, c.bond_eps_c,
                    [&](GlobalId a, GlobalId b, double mean) { return bond_eps_c(c, a, b, mean); });
  }
  m.initial_bonds = static_cast<std::int64_t>(m.bonds.size());
}

// The pair with the largest relative overlap (R_i + R_j - r) / (R_i + R_j); overlap 0 when none
// overlaps.
struct WorstOverlap {
  Index i = 0, j = 0;
  double overlap = 0;
};
WorstOverlap worst_overlap(const Model& m) {
  const ParticleStore& p = m.particles;
  double rmax = 0;
  for (double r : p.radius) rmax = std::max(rmax, r);
  WorstOverlap worst;
  NeighbourList::for_each_pair_within(p, m.box, 2.0 * rmax, [&](Index i, Index j, std::int8_t ix, std::int8_t iy) {
    const double dx = p.x[j] - p.x[i] + ix * m.box.length[0];
    const double dy = p.y[j] - p.y[i] + iy * m.box.length[1];
    const double contact = p.radius[i] + p.radius[j];
    const double overlap = (contact - std::sqrt(dx * dx + dy * dy)) / contact;
    if (overlap > worst.overlap) worst = {i, j, overlap};
  });
  return worst;
}

void check_overlaps(const Model& m, double tolerance) {
  const WorstOverlap w = worst_overlap(m);
  if (w.overlap > tolerance)
    throw InputError(fmt::format("particles {} and {} overlap by {:.3g}% of their contact "
                                 "distance (check.overlap allows {:.3g}%)",
                                 m.particles.gid[w.i], m.particles.gid[w.j], 100 * w.overlap,
                                 100 * tolerance));
}

// The length a pressure acts on when none is given: the periodic box along the driver's line.
std::optional<double> periodic_length(const Model& m, const Config& c, const std::array<double, 2>& tangent) {
  if (std::abs(tangent[1]) < 1e-12 && c.boundary_x == Boundary::periodic) return m.box.length[0];
  if (std::abs(tangent[0]) < 1e-12 && c.boundary_y == Boundary::periodic) return m.box.length[1];
  return std::nullopt;
}

void make_plates(Model& m, const Config& c) {
  ParticleStore& p = m.particles;
  for (std::size_t g = 0; g < c.plates.size(); ++g) {
    const PlateSpec& s = c.plates[g];
    Plate plate;
    plate.name = s.name;
    plate.drive.velocity = s.velocity;
    plate.drive.ramp_time = s.ramp_time;
    double lo = std::numeric_limits<double>::infinity(), hi = -lo;
    if (s.normal) {
      const double len = std::hypot((*s.normal)[0], (*s.normal)[1]);
      plate.normal = {(*s.normal)[0] / len, (*s.normal)[1] / len};
    }
    const auto t = plate.tangent();
    for (std::size_t k = 0; k < p.size(); ++k) {
      if (p.x[k] < s.region[0] || p.x[k] > s.region[2] || p.y[k] < s.region[1] ||
          p.y[k] > s.region[3])
        continue;
      if (p.motion_group[k] != free_motion)
        throw InputError(fmt::format("plate[{}].region: particle {} is already in plate '{}'",
                                     g, p.gid[k], m.plates[p.motion_group[k]].name));
      p.motion_group[k] = static_cast<std::int16_t>(g);
      p.tags[k] |= 1u << (g % 32);
      plate.members.push_back(static_cast<Index>(k));
      plate.member_mass += p.mass[k];
      const double along = p.x[k] * t[0] + p.y[k] * t[1];
      lo = std::min(lo, along);
      hi = std::max(hi, along);
    }
    if (plate.members.empty())
      throw InputError(fmt::format("plate[{}].region: selects no particles", g));
    plate.load.on = s.pressure.has_value();
    plate.load.pressure = s.pressure.value_or(0.0);
    plate.load.length = s.length ? *s.length
                                 : periodic_length(m, c, t).value_or(hi - lo + m.typical_spacing);
    plate.load.mass = s.mass.value_or(plate.member_mass);
    plate.load.damping = s.damping;
    m.plates.push_back(std::move(plate));
  }
}

// Random velocities of the free particles with zero net momentum and the requested rms speed.
void set_random_velocities(Model& m, double rms, std::uint64_t seed) {
  ParticleStore& p = m.particles;
  std::mt19937_64 rng(seed);
  // Box-Muller from raw 53-bit draws: the same numbers on every standard library.
  auto uniform = [&] { return (static_cast<double>(rng() >> 11) + 0.5) * 0x1.0p-53; };
  double px = 0, py = 0, mt = 0;
  std::vector<Index> free_ones;
  for (std::size_t k = 0; k < p.size(); ++k) {
    if (p.motion_group[k] != free_motion) continue;
    const double a = std::sqrt(-2.0 * std::log(uniform())), t = 2.0 * M_PI * uniform();
    p.vx[k] = a * std::cos(t);
    p.vy[k] = a * std::sin(t);
    px += p.mass[k] * p.vx[k]; py += p.mass[k] * p.vy[k]; mt += p.mass[k];
    free_ones.push_back(static_cast<Index>(k));
  }
  if (free_ones.size() < 2) return;
  double s2 = 0;
  for (Index k : free_ones) {
    p.vx[k] -= px / mt;
    p.vy[k] -= py / mt;
    s2 += p.vx[k] * p.vx[k] + p.vy[k] * p.vy[k];
  }
  const double scale = rms / std::sqrt(s2 / static_cast<double>(free_ones.size()));
  for (Index k : free_ones) { p.vx[k] *= scale; p.vy[k] *= scale; }
}

void apply_cell_strain(Model& m, const Config& c) {
  if (c.cell_strain[2] != 0 || c.cell_strain_rate[2] != 0)
    throw InputError("cell: the shear component (exy) is not supported yet; give [exx, eyy, 0]");
  for (int a = 0; a < 2; ++a) {
    if (c.cell_strain_rate[a] != 0 && !m.box.periodic[a])
      throw InputError(fmt::format("cell.strain_rate: the cell deforms only along periodic "
                                   "directions, and {} is free", a == 0 ? "x" : "y"));
    const double f = 1.0 + c.cell_strain[a];
    if (!(f > 0)) throw InputError("cell.strain: must be > -1");
    auto& pos = a == 0 ? m.particles.x : m.particles.y;
    for (auto& q : pos) q = m.box.lo[a] + f * (q - m.box.lo[a]);
    m.box.length[a] *= f;
    m.cell_strain_rate[a] = c.cell_strain_rate[a];
    m.cell_length0[a] = m.box.length[a];
  }
}

// The random lattice's discs: a disc of radius R has mass packing.mass (2R)^2. With packing.angle
// the discs are packed in a square about the region's centre that holds the region at any angle
// with 4 largest radii to spare (the layering along a wall fades within a few diameters), turned
// by the angle and cut to the discs whose centre is in the region: one packing per seed, loaded
// at any angle to it.
void add_random_packing(Model& m, const Config& c) {
  const PackingConfig& k = *c.packing;
  const auto& r = k.region;
  const double cx = 0.5 * (r[0] + r[2]), cy = 0.5 * (r[1] + r[3]);
  const double half = 0.5 * std::hypot(r[2] - r[0], r[3] - r[1]) + 4.0 * k.radius[1];
  PackingSpec s;
  s.region = k.angle_deg ? std::array<double, 4>{cx - half, cy - half, cx + half, cy + half} : k.region;
  s.periodic = {c.boundary_x == Boundary::periodic, c.boundary_y == Boundary::periodic};
  s.radius_min = k.radius[0];
  s.radius_max = k.radius[1];
  s.distribution = k.distribution == "log-uniform" ? RadiusDistribution::log_uniform : RadiusDistribution::uniform;
  s.solid_fraction = k.solid_fraction;
  s.overlap = k.overlap;
  s.max_iterations = k.max_iterations;
  s.seed = c.seed;
  Packing packing = random_packing(s);
  if (k.angle_deg) {
    const double a = *k.angle_deg * std::numbers::pi / 180.0, ca = std::cos(a), sa = std::sin(a);
    double area = 0;
    std::size_t kept = 0;
    for (std::size_t q = 0; q < packing.x.size(); ++q) {
      const double dx = packing.x[q] - cx, dy = packing.y[q] - cy;
      const double x = cx + ca * dx - sa * dy, y = cy + sa * dx + ca * dy;
      if (x < r[0] || x > r[2] || y < r[1] || y > r[3]) continue;
      packing.x[kept] = x, packing.y[kept] = y, packing.radius[kept] = packing.radius[q];
      area += std::numbers::pi * packing.radius[q] * packing.radius[q];
      ++kept;
    }
    packing.x.resize(kept), packing.y.resize(kept), packing.radius.resize(kept);
    packing.solid_fraction = area / ((r[2] - r[0]) * (r[3] - r[1]));
  }
  for (std::size_t q = 0; q < packing.x.size(); ++q) {
    const double radius = packing.radius[q];
    m.particles.add_owned(static_cast<GlobalId>(q), packing.x[q], packing.y[q], 0, 0, k.mass * 4.0 * radius * radius,
                          radius);
  }
  m.specimen.source = "random";
  m.specimen.solid_fraction = packing.solid_fraction;
  m.specimen.relax_iterations = packing.iterations;
}

ImportedPacking add_imported(Model& m, const Config& c) {
  const ImportConfig& k = *c.imported;
  ImportedPacking f = read_packing_file(k.file, k.format);
  const char* axis[2] = {"x", "y"};
  const bool periodic[2] = {c.boundary_x == Boundary::periodic, c.boundary_y == Boundary::periodic};
  for (int a = 0; a < 2; ++a)
    if (f.periodic[a] && !periodic[a])
      throw InputError(fmt::format("import.file: '{}' is periodic in {} (PeriodicBoundaries); set boundary.{} = "
                                   "\"periodic\"", k.file, axis[a], axis[a]));
  for (std::size_t q = 0; q < f.x.size(); ++q) {
    const double r = f.radius[q];
    m.particles.add_owned(static_cast<GlobalId>(q), f.x[q], f.y[q], f.vx.empty() ? 0.0 : f.vx[q],
                          f.vy.empty() ? 0.0 : f.vy[q], f.mass.empty() ? k.mass * 4.0 * r * r : f.mass[q], r,
                          f.tags.empty() ? 0u : f.tags[q]);
  }
  m.specimen.source = k.format;
  if (f.bounding_box) {
    const auto& b = *f.bounding_box;
    double area = 0;
    for (double r : f.radius) area += std::numbers::pi * r * r;
    m.specimen.solid_fraction = area / ((b[2] - b[0]) * (b[3] - b[1]));
  }
  return f;
}

// Largest relative overlap (R_i + R_j - r) / (R_i + R_j) of any pair.
double max_overlap(const Model& m) { return worst_overlap(m).overlap; }

}  // namespace

Model build_model(const Config& c) {
  Model m;
  const auto started = std::chrono::steady_clock::now();
  std::optional<ImportedPacking> imported;
  if (c.lattice) {
    add_triangular_lattice(m.particles, *c.lattice, 0);
    m.specimen.source = "lattice";
  } else if (c.packing) {
    add_random_packing(m, c);
  } else if (c.imported) {
    imported = add_imported(m, c);
  } else {
    for (std::size_t q = 0; q < c.particles.size(); ++q) {
      const ParticleSpec& s = c.particles[q];
      if (!(s.mass > 0)) throw InputError(fmt::format("particle[{}].mass: must be > 0, got {}", q, s.mass));
      if (!(s.radius > 0))
        throw InputError(fmt::format("particle[{}].radius: must be > 0, got {}", q, s.radius));
      m.particles.add_owned(static_cast<GlobalId>(q), s.x, s.y, s.vx, s.vy, s.mass, s.radius, s.tags);
    }
  }
  if (m.particles.size() == 0) throw InputError("scenario: no particles (give [lattice] or [[particle]])");
  m.particles.shrink_to_fit();  // (the slack of a generator's growth, before the bonds join it at the peak)
  make_box(m, c, imported ? imported->bounding_box : std::nullopt);
  make_bonds(m, c, imported ? &*imported : nullptr);
  check_overlaps(m, c.overlap_tolerance);
  if (c.packing || c.imported) {
    m.specimen.coordination = 2.0 * static_cast<double>(m.initial_bonds) / static_cast<double>(m.particles.size());
    m.specimen.max_overlap = std::max(0.0, max_overlap(m));
    m.specimen.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
  }
  m.contact_k = c.contact_k;
  m.mu_s = c.mu_s;
  m.mu_d = c.mu_d;
  for (std::size_t i = 0; i < c.walls.size(); ++i) {
    const WallSpec& w = c.walls[i];
    const double len = std::hypot(w.normal[0], w.normal[1]);
    Wall wall{w.name, w.point, {w.normal[0] / len, w.normal[1] / len}, w.velocity,
              w.k.value_or(c.dem.on ? c.dem.kn : c.contact_k), w.mu_s.value_or(c.mu_s),
              w.mu_d.value_or(c.dem.on ? c.dem.mu : c.mu_d), {}, 0.0};
    if (w.pressure) {
      const auto t = wall.tangent();
      const double vn = w.velocity[0] * wall.normal[0] + w.velocity[1] * wall.normal[1];
      if (std::abs(vn) > 1e-12 * std::hypot(w.velocity[0], w.velocity[1]))
        throw InputError(fmt::format("wall[{}].velocity: with a pressure, the velocity must lie along the "
                                     "wall (its normal part is set by the load), got [{}, {}]",
                                     i, w.velocity[0], w.velocity[1]));
      const auto length = w.length ? w.length : periodic_length(m, c, t);
      if (!length) throw InputError(fmt::format("wall[{}].length: needed with a pressure (the wall is not along a periodic direction)", i));
      if (!w.mass) throw InputError(fmt::format("wall[{}].mass: needed with a pressure", i));
      wall.load = NormalLoad{.on = true, .pressure = *w.pressure, .length = *length, .mass = *w.mass,
                             .damping = w.damping, .speed = 0.0};
    }
    m.walls.push_back(wall);
  }
  m.gravity = c.gravity;
  for (const Wall& w : m.walls)
    for (std::size_t k = 0; k < m.particles.size(); ++k) {
      const double r = m.particles.radius[k];
      const double overlap = (r - w.distance(m.particles.x[k], m.particles.y[k], 0.0)) / r;
      if (overlap > c.overlap_tolerance)
        throw InputError(fmt::format("particle {} overlaps wall '{}' by {:.3g}% of its radius "
                                     "(check.overlap allows {:.3g}%)",
                                     m.particles.gid[k], w.name, 100 * overlap,
                                     100 * c.overlap_tolerance));
    }
  double d = 0;
  for (double r : m.particles.radius) d += 2.0 * r;
  m.typical_spacing = d / static_cast<double>(m.particles.size());
  make_plates(m, c);
  if (c.initial_velocity_rms > 0) set_random_velocities(m, c.initial_velocity_rms, c.seed);
  for (std::size_t k = 0; k < m.particles.size(); ++k)
    if (m.particles.motion_group[k] == free_motion) m.particles.damping[k] = c.viscosity;
  if (c.dem.on) {  // the comparison model, set up on the bonds as made (before any cell strain)
    m.dem.params = c.dem;
    dem_setup(m);
  }
  apply_cell_strain(m, c);
  return m;
}

}  // namespace lsm
