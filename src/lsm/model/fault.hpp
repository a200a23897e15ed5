#pragma once
// A fault (the [fault] table): the lattice split into two bonded blocks along a rough interface
// y = y0 + h(x), h periodic over the box length, with an optional unbonded gouge band around it.
// Experiments find the blocks and the gouge by the tag bits below.
#include <cstdint>
#include <functional>
#include <vector>

#include "lsm/core/box.hpp"
#include "lsm/model/model.hpp"
#include "lsm/scenario/config.hpp"

namespace lsm {

// Bits of ParticleStore::tags set by the fault split (plates use the low bits).
inline constexpr std::uint32_t tag_lower_block = 1u << 28;  // bonded block below the interface
inline constexpr std::uint32_t tag_upper_block = 1u << 29;  // bonded block above it
inline constexpr std::uint32_t tag_gouge = 1u << 30;        // unbonded: in the gouge band, or cut off
inline constexpr std::uint32_t fault_tags = tag_lower_block | tag_upper_block | tag_gouge;

// h(x) = sum_n amplitude[n] sin(wavenumber[n] x + phase[n]); every wavenumber is 2 pi n / L.
struct FaultProfile {
  double y0 = 0;
  double length = 1;  // period: the box length in x
  std::vector<double> amplitude, wavenumber, phase;

  double height(double x) const;                        // h(x)
  double interface_y(double x) const { return y0 + height(x); }
  double rms() const;                                   // over one period: sqrt(sum a^2 / 2)
};

// The profile a [fault] table describes over `box` (x periodic). Self-affine: modes n with
// L/n within [min_wavelength, max_wavelength], amplitudes proportional to k_n^-(1/2 + H) scaled so
// that the rms is fault.rms, phases uniform from the seed (stream fault_phase, key n), so one mode
// keeps its phase when the wavelength range changes. Throws InputError for a sinusoid that does not
// fit the box or a wavelength range with no mode in it.
FaultProfile make_fault_profile(const FaultConfig& f, const Box& box, std::uint64_t seed);

// The profile of a scenario's fault, over the box its lattice makes (for experiments).
FaultProfile fault_profile(const Config& c);

struct FaultSplit {
  std::int64_t lower = 0, upper = 0, gouge = 0;  // particles tagged with each bit
  std::int64_t cut_off = 0;        // of the gouge: block fragments no longer bonded to their block
  std::int64_t bonds_removed = 0;  // crossing the interface, or touching the gouge
};

// Tags every particle lower / upper / gouge by where its centre lies (gouge: vertical distance to
// the interface at most gouge_thickness / 2), removes every bond that joins different blocks,
// touches a gouge particle or whose segment crosses the interface, then moves any piece of a block
// not bonded to the block's largest piece into the gouge, so that each block is one connected body.
// With `gouge_grains` (the hook for [grains] fill = "gouge"), it is called with the gouge set
// (gouge[k] != 0) while the lattice bonds are all there, to cut the gouge into grains; bonds
// between two gouge particles are then kept, for the grains to class (model/grains.cpp).
using GougeGrains = std::function<void(Model& m, const std::vector<char>& gouge)>;
FaultSplit split_at_fault(Model& m, const FaultProfile& profile, double gouge_thickness,
                          const GougeGrains& gouge_grains = {});

}  // namespace lsm
