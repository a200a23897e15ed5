// Grains ([grains], model/grains.cpp): sizes reached follow the requested law (Kolmogorov-Smirnov),
// every grain is connected through its own bonds, bond classes, the gouge band cut into unbonded
// grains, and the angular momentum of spinning grains kept by the stepper to round-off.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <map>
#include <numbers>
#include <numeric>
#include <vector>

#include "lsm/model/build.hpp"
#include "lsm/model/fault.hpp"
#include "lsm/model/grains.hpp"
#include "lsm/run/runner.hpp"
#include "lsm/scenario/scenario.hpp"
#include "lsm/stepper/simulation.hpp"

namespace lsm {
namespace {

Config scenario(const std::string& text) { return parse_scenario_string(text, {}, "test"); }

// Particles per grain id (ids from 0); every particle with grain >= 0.
std::vector<std::int64_t> grain_sizes(const Model& m) {
  std::vector<std::int64_t> sizes;
  for (std::size_t k = 0; k < m.particles.size(); ++k) {
    const std::int32_t g = m.particles.grain[k];
    if (g < 0) continue;
    if (static_cast<std::size_t>(g) >= sizes.size()) sizes.resize(static_cast<std::size_t>(g) + 1, 0);
    ++sizes[static_cast<std::size_t>(g)];
  }
  return sizes;
}

// Kolmogorov-Smirnov distance between the sizes and a discrete law given by its weights on
// [lo, hi]: the largest gap between the two CDFs at the integers.
double ks_discrete(std::vector<std::int64_t> sizes, std::int64_t lo, std::int64_t hi,
                   const std::function<double(double)>& weight) {
  std::sort(sizes.begin(), sizes.end());
  double total = 0;
  for (std::int64_t s = lo; s <= hi; ++s) total += weight(static_cast<double>(s));
  double cdf = 0, d = 0;
  std::size_t below = 0;
  for (std::int64_t s = lo; s <= hi; ++s) {
    cdf += weight(static_cast<double>(s)) / total;
    while (below < sizes.size() && sizes[below] <= s) ++below;
    d = std::max(d, std::abs(static_cast<double>(below) / static_cast<double>(sizes.size()) - cdf));
  }
  return d;
}

std::string grains_lattice(int nx, int ny, const std::string& grains) {
  return "[lattice]\nnx = " + std::to_string(nx) + "\nny = " + std::to_string(ny) +
         "\n[bond]\neps_c = 0.02\n[grains]\n" + grains;
}

struct Law {
  const char* name;
  std::string keys;
  std::int64_t lo, hi;
  std::function<double(double)> weight;
};

// The laws written out here, independently of grain_size_cdf.
std::vector<Law> laws() {
  auto lognormal = [](double median, double sigma) {
    return [=](double s) {
      auto phi = [&](double x) { return 0.5 * std::erfc(-(std::log(x) - std::log(median)) / (sigma * std::sqrt(2.0))); };
      return phi(s + 0.5) - phi(s - 0.5);
    };
  };
  return {
      {"uniform", "distribution = \"uniform\"\nmin_size = 5\nmax_size = 40\n", 5, 40, [](double) { return 1.0; }},
      {"lognormal", "distribution = \"lognormal\"\nmedian = 15.0\nsigma = 0.6\nmin_size = 3\nmax_size = 120\n", 3, 120,
       lognormal(15.0, 0.6)},
      {"powerlaw", "distribution = \"powerlaw\"\nexponent = 1.8\nmin_size = 3\nmax_size = 300\n", 3, 300,
       [](double s) { return std::pow(s, -1.8); }},
  };
}

TEST(Grains, SizesReachedFollowTheRequestedLawByKolmogorovSmirnov) {
  for (const Law& law : laws()) {
    const Model m = build_model(scenario("seed = 1\n" + grains_lattice(160, 160, law.keys)));
    const std::vector<std::int64_t> sizes = grain_sizes(m);
    const double n = static_cast<double>(sizes.size());
    const double d = ks_discrete(sizes, law.lo, law.hi, law.weight);
    const double critical = 1.628 / std::sqrt(n);  // significance 1% (conservative for a discrete law)
    // A wrong law is rejected at the same size: the sizes against the law with its parameter off.
    double d_wrong = 0;
    if (std::string(law.name) == "uniform") d_wrong = ks_discrete(sizes, 5, 48, law.weight);
    if (std::string(law.name) == "lognormal")
      d_wrong = ks_discrete(sizes, law.lo, law.hi, [](double s) {
        auto phi = [&](double x) { return 0.5 * std::erfc(-(std::log(x) - std::log(18.0)) / (0.6 * std::sqrt(2.0))); };
        return phi(s + 0.5) - phi(s - 0.5);
      });
    if (std::string(law.name) == "powerlaw") d_wrong = ks_discrete(sizes, law.lo, law.hi, [](double s) { return std::pow(s, -2.1); });
    std::int64_t total = 0;
    for (auto s : sizes) total += s;
    std::printf("[ figures ] grains %s: %zu grains on %lld particles, KS D = %.4f (critical %.4f at 1%%), "
                "wrong law D = %.4f\n",
                law.name, sizes.size(), static_cast<long long>(total), d, critical, d_wrong);
    EXPECT_EQ(total, static_cast<std::int64_t>(m.particles.size())) << law.name << ": every particle in a grain";
    EXPECT_LT(d, critical) << law.name;
    EXPECT_GT(d_wrong, critical) << law.name << ": the test would see a wrong law";
  }
}

// Union-find over the particles joined by bonds inside one grain: pieces per grain.
std::vector<int> pieces_per_grain(const Model& m) {
  const ParticleStore& p = m.particles;
  std::vector<Index> parent(p.size());
  std::iota(parent.begin(), parent.end(), Index{0});
  auto root = [&](Index a) {
    while (parent[a] != a) a = parent[a] = parent[parent[a]];
    return a;
  };
  for (std::size_t q = 0; q < m.bonds.size(); ++q)
    if (p.grain[m.bonds.i[q]] == p.grain[m.bonds.j[q]] && p.grain[m.bonds.i[q]] >= 0)
      parent[root(m.bonds.i[q])] = root(m.bonds.j[q]);
  std::vector<std::vector<Index>> roots(grain_sizes(m).size());
  for (std::size_t k = 0; k < p.size(); ++k)
    if (p.grain[k] >= 0) roots[static_cast<std::size_t>(p.grain[k])].push_back(root(static_cast<Index>(k)));
  std::vector<int> pieces;
  for (auto& r : roots) {
    std::sort(r.begin(), r.end());
    pieces.push_back(static_cast<int>(std::unique(r.begin(), r.end()) - r.begin()));
  }
  return pieces;
}

TEST(Grains, EveryGrainIsConnectedThroughItsOwnBonds) {
  const std::vector<std::string> cases = {
      grains_lattice(120, 120, "distribution = \"powerlaw\"\nexponent = 1.5\nmax_size = 400\nbonded_between = false\n"),
      grains_lattice(120, 120, "distribution = \"lognormal\"\naspect_max = 3.0\nintra_eps_c = 0.2\n"),
      // A lattice at 30 degrees cut to a rectangle, grains in part of it.
      "[lattice]\nangle = 30.0\nregion = [0.0, 0.0, 80.0, 60.0]\n[bond]\neps_c = 0.02\n[grains]\nregion = [10.0, 10.0, 70.0, 50.0]\n",
  };
  for (const std::string& text : cases) {
    const Model m = build_model(scenario(text));
    const std::vector<int> pieces = pieces_per_grain(m);
    const int broken = static_cast<int>(std::count_if(pieces.begin(), pieces.end(), [](int n) { return n != 1; }));
    std::int64_t outside = 0;
    for (auto g : m.particles.grain) outside += g < 0;
    std::printf("[ figures ] contiguity: %zu grains, %d not one connected piece, %lld particles in no grain\n",
                pieces.size(), broken, static_cast<long long>(outside));
    EXPECT_EQ(broken, 0);
    EXPECT_GT(pieces.size(), 20u);
  }
}

TEST(Grains, BondsInsideAndBetweenGrainsTakeTheirClassesAndAGougeHasNoBondsBetweenGrains) {
  const Model m = build_model(scenario(grains_lattice(60, 60,
      "intra_k = 3.0\nintra_eps_c = 0.1\ninter_k = 0.5\ninter_eps_c = 0.01\nregion = [0.0, 0.0, 30.0, 60.0]\n")));
  const ParticleStore& p = m.particles;
  std::int64_t inside = 0, between = 0, plain = 0;
  for (std::size_t q = 0; q < m.bonds.size(); ++q) {
    const auto gi = p.grain[m.bonds.i[q]], gj = p.grain[m.bonds.j[q]];
    const double r0 = m.bonds.r0[q], k = m.bonds.k(q), strain = m.bonds.r_cut[q] / r0 - 1;
    if (gi < 0 && gj < 0) {
      ++plain;
      EXPECT_DOUBLE_EQ(k, 1.0);
      EXPECT_NEAR(strain, 0.02, 1e-12);
    } else if (gi == gj) {
      ++inside;
      EXPECT_DOUBLE_EQ(k, 3.0);
      EXPECT_NEAR(strain, 0.1, 1e-12);
    } else {
      ++between;  // between two grains, or a grain and the plain lattice at x > 30
      EXPECT_DOUBLE_EQ(k, 0.5);
      EXPECT_NEAR(strain, 0.01, 1e-12);
    }
  }
  EXPECT_GT(inside, 0);
  EXPECT_GT(between, 0);
  EXPECT_GT(plain, 0);
  const Model gouge = build_model(scenario(grains_lattice(60, 60, "bonded_between = false\n")));
  std::int64_t joined = 0;
  for (std::size_t q = 0; q < gouge.bonds.size(); ++q)
    joined += gouge.particles.grain[gouge.bonds.i[q]] != gouge.particles.grain[gouge.bonds.j[q]];
  EXPECT_EQ(joined, 0);
  // 3 bonds per particle in a lattice; each grain of s particles keeps fewer than 3 s.
  EXPECT_LT(gouge.bonds.size(), m.bonds.size());
}

TEST(Grains, TheFaultGougeBandIsCutIntoGrainsUnbondedToEachOtherAndToTheBlocks) {
  const Config c = scenario(
      "[lattice]\nnx = 96\nny = 60\n[boundary]\nx = \"periodic\"\n[bond]\neps_c = 0.02\n"
      "[fault]\nprofile = \"self-affine\"\nrms = 1.5\ngouge_thickness = 8.0\n"
      "[grains]\nfill = \"gouge\"\ndistribution = \"powerlaw\"\nexponent = 1.6\nmin_size = 2\nmax_size = 60\n"
      "bonded_between = false\nintra_eps_c = 0.05\n");
  const Model m = build_model(c);
  const ParticleStore& p = m.particles;
  std::int64_t gouge = 0, gouge_without_grain = 0, block_with_grain = 0;
  for (std::size_t k = 0; k < p.size(); ++k) {
    const bool in_gouge = (p.tags[k] & tag_gouge) != 0;
    gouge += in_gouge;
    gouge_without_grain += in_gouge && p.grain[k] < 0;
    block_with_grain += !in_gouge && p.grain[k] >= 0;
  }
  std::int64_t across = 0;
  for (std::size_t q = 0; q < m.bonds.size(); ++q) {
    const Index i = m.bonds.i[q], j = m.bonds.j[q];
    const bool gi = (p.tags[i] & tag_gouge) != 0, gj = (p.tags[j] & tag_gouge) != 0;
    across += (gi != gj) || (gi && p.grain[i] != p.grain[j]);
    if (gi && gj) {
      EXPECT_NEAR(m.bonds.r_cut[q] / m.bonds.r0[q] - 1, 0.05, 1e-12);
    }
  }
  const std::vector<int> pieces = pieces_per_grain(m);
  const auto sizes = grain_sizes(m);
  std::printf("[ figures ] gouge band: %lld particles in %zu grains (mean %.2f), bonds across grains or to the blocks %lld\n",
              static_cast<long long>(gouge), sizes.size(), static_cast<double>(gouge) / static_cast<double>(sizes.size()),
              static_cast<long long>(across));
  EXPECT_GT(gouge, 0);
  EXPECT_EQ(gouge_without_grain, 0);
  EXPECT_EQ(block_with_grain, 0);
  EXPECT_EQ(across, 0);
  EXPECT_TRUE(std::all_of(pieces.begin(), pieces.end(), [](int n) { return n == 1; }));
  EXPECT_GT(sizes.size(), 10u);
}

// Sum of m (x vy - y vx) over the particles.
double angular_momentum(const ParticleStore& p) {
  double l = 0;
  for (std::size_t k = 0; k < p.n_owned; ++k) l += p.mass[k] * (p.x[k] * p.vy[k] - p.y[k] * p.vx[k]);
  return l;
}

// Each grain spun rigidly about its centre of mass at omega (all in one sense, so the total does
// not cancel), then stepped without viscosity; the largest relative change of the total angular
// momentum. Non-round grains turning in place knock into their neighbours.
double spin_and_step(const std::string& text, double omega, int steps, std::int64_t& contacts_seen) {
  const Config c = scenario(text);
  Model m = build_model(c);
  ParticleStore& p = m.particles;
  const auto sizes = grain_sizes(m);
  std::vector<double> cx(sizes.size(), 0), cy(sizes.size(), 0);
  for (std::size_t k = 0; k < p.size(); ++k) {
    cx[p.grain[k]] += p.x[k] / static_cast<double>(sizes[p.grain[k]]);
    cy[p.grain[k]] += p.y[k] / static_cast<double>(sizes[p.grain[k]]);
  }
  for (std::size_t k = 0; k < p.size(); ++k) {
    const double w = omega;
    p.vx[k] = -w * (p.y[k] - cy[p.grain[k]]);
    p.vy[k] = w * (p.x[k] - cx[p.grain[k]]);
  }
  Simulation sim(std::move(m), step_params(c));
  const double l0 = angular_momentum(sim.model().particles);
  double worst = 0;
  contacts_seen = 0;
  for (int s = 0; s < steps; ++s) {
    sim.step();
    const PairList& pl = sim.neighbours().pairs();
    const ParticleStore& q = sim.model().particles;
    std::int64_t touching = 0;
    for (std::size_t a = 0; a < pl.size(); ++a)
      touching += std::hypot(q.x[pl.j[a]] - q.x[pl.i[a]], q.y[pl.j[a]] - q.y[pl.i[a]]) < pl.r0[a];
    contacts_seen = std::max(contacts_seen, touching);
    worst = std::max(worst, std::abs(angular_momentum(sim.model().particles) - l0) / std::abs(l0));
  }
  return worst;
}

TEST(Grains, SpinningGrainsKeepTheirAngularMomentumWithoutViscosity) {
  std::int64_t contacts = 0;
  // A lone grain: the whole 12 x 12 lattice (min = max = 144), spun at 0.02 rad per unit time.
  const double lone = spin_and_step(
      "[lattice]\nnx = 12\nny = 12\n[grains]\ndistribution = \"uniform\"\nmin_size = 144\nmax_size = 144\n"
      "[time]\ndt = 0.1\n", 0.02, 3000, contacts);
  // A set of grains unbonded to each other, spinning side by side, so they collide
  // (frictionless: friction between non-rotating discs is not central and exchanges angular
  // momentum with the spins they do not have).
  std::int64_t collisions = 0;
  const double set = spin_and_step(
      "[lattice]\nnx = 30\nny = 30\n[bond]\neps_c = 0.05\n[grains]\nmin_size = 10\nmax_size = 60\n"
      "bonded_between = false\nintra_eps_c = 0.05\n[time]\ndt = 0.1\n", 0.02, 3000, collisions);
  std::printf("[ figures ] angular momentum, 3000 steps, no viscosity: lone grain max relative change %.3g; "
              "%s grains colliding (up to %lld contacts) %.3g\n",
              lone, "30 x 30 lattice of", static_cast<long long>(collisions), set);
  EXPECT_LT(lone, 1e-12);
  EXPECT_LT(set, 1e-12);
  EXPECT_GT(collisions, 0);
}

// A lattice at any angle cut to a rectangle (lattice.region): every site of the rotated lattice
// inside it and none outside, so the specimen has the lattice's density, flat ends for plates and
// nearest neighbours at exactly the spacing.
TEST(LatticeRegion, ARotatedLatticeFillsTheRectangleAtItsDensity) {
  for (const double angle : {0.0, 15.0, 30.0, 47.0}) {
    const Model m = build_model(scenario("[lattice]\nangle = " + std::to_string(angle) +
                                         "\norigin = [0.3, 0.2]\nregion = [0.0, 0.0, 40.0, 48.0]\n"));
    const ParticleStore& p = m.particles;
    bool inside = true;
    double ymin = INFINITY, ymax = -INFINITY;
    for (std::size_t k = 0; k < p.size(); ++k) {
      inside = inside && p.x[k] >= 0 && p.x[k] <= 40 && p.y[k] >= 0 && p.y[k] <= 48;
      ymin = std::min(ymin, p.y[k]);
      ymax = std::max(ymax, p.y[k]);
    }
    // Sites in the rectangle: area over sqrt(3)/2 per site, give or take the rough perimeter.
    const double expected = 40.0 * 48.0 / (std::sqrt(3.0) / 2.0), perimeter = 2 * (40.0 + 48.0);
    std::int64_t short_bonds = 0;
    for (std::size_t q = 0; q < m.bonds.size(); ++q) short_bonds += std::abs(m.bonds.r0[q] - 1.0) > 1e-9;
    std::printf("[ figures ] lattice at %g degrees in 40 x 48: %zu particles (area / (sqrt(3)/2) = %.0f), "
                "%zu bonds, ends at y = %.3f and %.3f\n",
                angle, p.size(), expected, m.bonds.size(), ymin, 48.0 - ymax);
    EXPECT_TRUE(inside);
    EXPECT_NEAR(static_cast<double>(p.size()), expected, 0.5 * perimeter);
    EXPECT_LT(ymin, 1.0);           // the ends reach the rectangle's: flat within a row spacing
    EXPECT_GT(ymax, 47.0);
    EXPECT_EQ(short_bonds, 0);      // bonds are nearest neighbours of the lattice only
    EXPECT_GT(static_cast<double>(m.bonds.size()), 2.8 * static_cast<double>(p.size()));
  }
}


// Grains on the random lattice ([packing] + [grains]): growth along bonds works on any bond graph.
// The sizes follow the law (KS at 1%), every grain is one connected piece, the bonds take their
// classes, and the cement bonds between grains point every way: their direction moments
// |<e^{2i theta}>| and |<e^{6i theta}>| are a few hundredths, where on the regular lattice every
// bond has |<e^{6i theta}>| = 1 (the lattice's three directions, the cause of its strength
// anisotropy, architecture.md). The bonds around one dense disc sit about 60 degrees apart, so
// the 6-fold moment stays above 1/sqrt(bonds): measured 0.008-0.045 over seeds 1-6.
TEST(GrainsOnRandomPacking, FollowTheLawAreContiguousClassTheirBondsAndTheCementPointsEveryWay) {
  const std::string grains =
      "[grains]\ndistribution = \"lognormal\"\nmedian = 15.0\nsigma = 0.6\nmin_size = 3\nmax_size = 120\n"
      "intra_k = 3.0\nintra_eps_c = 0.1\ninter_k = 0.5\ninter_eps_c = 0.01\n";
  const Model m = build_model(scenario("seed = 3\n[packing]\nregion = [0.0, 0.0, 60.0, 60.0]\nangle = 0.0\n[bond]\neps_c = 0.02\n" + grains));
  const ParticleStore& p = m.particles;
  const std::vector<std::int64_t> sizes = grain_sizes(m);
  std::int64_t total = 0;
  for (auto s : sizes) total += s;
  EXPECT_EQ(total, static_cast<std::int64_t>(p.size())) << "every particle in a grain";
  const Law law = laws()[1];
  const double d = ks_discrete(sizes, law.lo, law.hi, law.weight);
  const double critical = 1.628 / std::sqrt(static_cast<double>(sizes.size()));
  const double d_wrong = ks_discrete(sizes, law.lo, law.hi, [](double s) {
    auto phi = [&](double x) { return 0.5 * std::erfc(-(std::log(x) - std::log(22.0)) / (0.6 * std::sqrt(2.0))); };
    return phi(s + 0.5) - phi(s - 0.5);
  });
  const std::vector<int> pieces = pieces_per_grain(m);
  const auto split = std::count_if(pieces.begin(), pieces.end(), [](int n) { return n != 1; });

  std::int64_t inside = 0, between = 0, wrong_class = 0;
  double c2 = 0, s2 = 0, c6 = 0, s6 = 0;
  for (std::size_t q = 0; q < m.bonds.size(); ++q) {
    const Index i = m.bonds.i[q], j = m.bonds.j[q];
    const double k = m.bonds.k(q), strain = m.bonds.r_cut[q] / m.bonds.r0[q] - 1;
    if (p.grain[i] == p.grain[j]) {
      ++inside;
      wrong_class += !(k == 3.0 && std::abs(strain - 0.1) < 1e-12);
      continue;
    }
    ++between;
    wrong_class += !(k == 0.5 && std::abs(strain - 0.01) < 1e-12);
    const double theta = std::atan2(p.y[j] - p.y[i], p.x[j] - p.x[i]);
    c2 += std::cos(2 * theta), s2 += std::sin(2 * theta), c6 += std::cos(6 * theta), s6 += std::sin(6 * theta);
  }
  const double nb = static_cast<double>(between);
  const double m2 = std::hypot(c2, s2) / nb, m6 = std::hypot(c6, s6) / nb;
  std::printf("[ figures ] grains on a random packing 60 x 60 (cut, packing.angle = 0): %zu particles, %zu grains, KS D = %.4f (critical %.4f at "
              "1%%, median 22 instead: %.4f), %lld grains not one piece; bonds inside %lld, between %lld; cement "
              "direction moments |<e^2it>| = %.4f, |<e^6it>| = %.4f at %.1f deg (noise 1/sqrt(n) = %.4f; regular lattice: 1)\n",
              p.size(), sizes.size(), d, critical, d_wrong, static_cast<long long>(split), static_cast<long long>(inside),
              static_cast<long long>(between), m2, m6, std::atan2(s6, c6) * 30 / std::numbers::pi, 1 / std::sqrt(nb));
  EXPECT_LT(d, critical);
  EXPECT_GT(d_wrong, critical);
  EXPECT_EQ(split, 0);
  EXPECT_EQ(wrong_class, 0);
  EXPECT_GT(between, 1000);
  EXPECT_LT(m2, 0.05);
  EXPECT_LT(m6, 0.1);  // a tenth of the regular lattice's
}

// packing.angle: the specimen is cut from one packing per seed turned by the angle. A square region
// turned by 90 degrees holds the same discs as at 0, turned; at 30 the cut still fills the region
// (no wall: discs reach every edge) at the packing's density.
TEST(GrainsOnRandomPacking, ATurnedPackingIsThePacking) {
  auto build = [](double angle, const std::string& region) {
    return build_model(scenario("seed = 2\n[packing]\nregion = " + region + "\nangle = " + std::to_string(angle) + "\n"));
  };
  const Model a = build(0.0, "[0.0, 0.0, 30.0, 30.0]"), b = build(90.0, "[0.0, 0.0, 30.0, 30.0]");
  // b's discs turned back by -90 degrees about the centre (15, 15): (x, y) -> (y, 30 - x).
  std::vector<std::array<double, 3>> pa, pb;
  for (std::size_t k = 0; k < a.particles.size(); ++k) pa.push_back({a.particles.x[k], a.particles.y[k], a.particles.radius[k]});
  for (std::size_t k = 0; k < b.particles.size(); ++k)
    pb.push_back({b.particles.y[k], 30.0 - b.particles.x[k], b.particles.radius[k]});
  std::sort(pa.begin(), pa.end());
  std::sort(pb.begin(), pb.end());
  double worst = 0;
  if (pa.size() == pb.size())
    for (std::size_t k = 0; k < pa.size(); ++k)
      for (int c = 0; c < 3; ++c) worst = std::max(worst, std::abs(pa[k][c] - pb[k][c]));
  const Model t = build(30.0, "[0.0, 0.0, 40.0, 48.0]");
  double xmin = INFINITY, xmax = -INFINITY, ymin = INFINITY, ymax = -INFINITY;
  for (std::size_t k = 0; k < t.particles.size(); ++k) {
    xmin = std::min(xmin, t.particles.x[k]), xmax = std::max(xmax, t.particles.x[k]);
    ymin = std::min(ymin, t.particles.y[k]), ymax = std::max(ymax, t.particles.y[k]);
  }
  const double coordination = 2.0 * static_cast<double>(t.bonds.size()) / static_cast<double>(t.particles.size());
  std::printf("[ figures ] turned packing: 30 x 30 at 0 and 90 degrees %zu / %zu discs, largest difference %.3g; "
              "40 x 48 at 30 degrees %zu discs, solid fraction %.4f, coordination %.3f, edges %.3f %.3f %.3f %.3f\n",
              pa.size(), pb.size(), worst, t.particles.size(), t.specimen.solid_fraction, coordination, xmin, ymin,
              40 - xmax, 48 - ymax);
  ASSERT_EQ(pa.size(), pb.size());
  EXPECT_LT(worst, 1e-9);
  EXPECT_GE(t.specimen.solid_fraction, 0.82);
  EXPECT_GE(coordination, 5.0);
  for (double gap : {xmin, ymin, 40 - xmax, 48 - ymax}) EXPECT_LT(gap, 0.6);  // within a radius of every edge
  EXPECT_THROW(scenario("[packing]\nregion = [0.0, 0.0, 30.0, 30.0]\nangle = 10.0\n[boundary]\nx = \"periodic\"\n"),
               ScenarioError);
}

}  // namespace
}  // namespace lsm
