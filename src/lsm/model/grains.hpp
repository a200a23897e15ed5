#pragma once
// Grains (MODEL.md section 6): particles cut into contiguous grains grown from seeds along the
// bonds, with sizes (in particles) drawn from a discrete law; the bonds are then classed as inside
// a grain or between grains, each class with its own stiffness and strength.
#include <cstdint>
#include <functional>
#include <vector>

#include "lsm/model/model.hpp"
#include "lsm/scenario/config.hpp"

namespace lsm {

// The discrete law of grain sizes: cdf[s - min_size] = P(size <= s) for s in [min_size, max_size].
// uniform: P(s) equal; lognormal: P(s) ~ Phi(ln(s + 1/2)) - Phi(ln(s - 1/2)) for ln s normal with
// median and sigma; powerlaw: P(s) ~ s^-exponent. All truncated to [min_size, max_size].
std::vector<double> grain_size_cdf(const GrainConfig& g);

struct GrainStats {
  std::int32_t grains = 0;           // grains made
  std::int64_t short_pockets = 0;    // seeds whose free pocket was smaller than the size drawn for them
  std::int64_t merged = 0;           // particles of pockets below min_size joined to a neighbouring grain
  std::int64_t unplaced = 0;         // sizes drawn but never placed (the region ran out)
};

// Cuts the particles with eligible[k] into grains numbered first_id, first_id + 1, ... (written to
// ParticleStore::grain), growing each along m.bonds between eligible particles. Deterministic from
// the seed, O(N log N). Every eligible particle ends in exactly one grain, and every grain is
// connected through bonds between its own particles.
//
// Seeds: the free particle with the fewest free neighbours (ties by a random key), so the fill
// hugs what is already filled. Sizes: drawn from grain_size_cdf; a grain grows in the order of an
// elliptical distance from its seed (random aspect ratio and angle, rough edges), less 3 r0 per
// neighbour already taken (so it fills the crevices next to it and leaves few pockets), until it
// has its size. A seed whose free pocket is smaller than its size takes the largest size drawn
// earlier and not yet placed that fits, and its own size waits for a later seed, so the sizes
// reached are the sizes drawn; a pocket that nothing drawn fits (or below min_size) joins the
// smallest grain it touches (about 1% of the particles).
GrainStats make_grains(Model& m, const std::vector<char>& eligible, const GrainConfig& g,
                       std::uint64_t seed, std::int32_t first_id = 0);

// Critical strain of the bond between two particles for a class whose mean strength is `mean`
// (disorder applied by the builder; infinite: unbreakable).
using BondStrength = std::function<double(GlobalId a, GlobalId b, double mean)>;

// Sets the stiffness and breaking length of every bond touching a grain: inside one grain
// intra_k / intra_eps_c, else (between grains, or a grain and ungrained particles) inter_k /
// inter_eps_c; removes the latter when bonded_between is false. Returns the bonds removed.
std::int64_t set_grain_bonds(Model& m, const GrainConfig& g, double bond_k, double bond_eps_c,
                             const BondStrength& strength);

}  // namespace lsm
