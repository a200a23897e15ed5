#pragma once
// The resolved scenario: plain data, filled and validated by scenario/scenario.cpp from a TOML file,
// consumed by model/build.cpp. Every field here has exactly one key in scenario/schema.cpp.
#include <array>
#include <cstdint>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include "lsm/dem/dem_model.hpp"

namespace lsm {

inline constexpr double unbreakable = std::numeric_limits<double>::infinity();

struct LatticeConfig {
  int nx = 16;                         // particles per row
  int ny = 16;                         // rows
  double spacing = 1.0;                // r0, model units
  double angle_deg = 0.0;              // orientation of the first bond direction from +x
  double mass = 1.0;
  std::array<double, 2> origin{0.0, 0.0};
  // [xmin, ymin, xmax, ymax]: fill this rectangle with the (rotated) lattice instead of nx by ny
  // rows, so that a lattice at any angle makes a rectangular specimen with flat ends.
  std::optional<std::array<double, 4>> region;
};

// [packing]: the random lattice (model/packing.cpp), polydisperse discs filling a region, bonded
// to their nearest neighbours.
struct PackingConfig {
  std::string type = "random";
  std::array<double, 4> region{0, 0, 20, 20};   // xmin, ymin, xmax, ymax
  std::array<double, 2> radius{0.4, 0.6};       // range of the radii
  std::string distribution = "uniform";        // "uniform" or "log-uniform" in the radius
  double solid_fraction = 0.84;                // target disc area over region area
  double overlap = 0.01;                       // largest (R_i + R_j - r) / (R_i + R_j) left
  double bond_gap = 0.05;                      // bond every pair with r - R_i - R_j below this
  double coordination = 5.5;                   // then the next-closest pairs until 2 bonds / N reaches this
  double mass = 1.0;                           // of a disc of radius 1/2; others scale with R^2
  std::int64_t max_iterations = 20000;         // of the relaxation
  std::optional<double> angle_deg;             // given: cut from a larger packing turned by this angle
};

// [import]: particles (and bonds) read from a file (model/import.cpp).
struct ImportConfig {
  std::string file;                            // absolute, or relative to the working directory
  std::string format;                          // "csv" or "esys"
  double mass = 1.0;                           // of a disc of radius 1/2 with no mass given
  std::optional<double> bond_gap;              // also bond every pair with r - R_i - R_j below this
};

struct ParticleSpec {                  // one [[particle]] entry
  double x = 0, y = 0, vx = 0, vy = 0;
  double radius = 0.5;
  double mass = 1.0;
  std::uint32_t tags = 0;
};

struct BondSpec {                      // one [[bond]] entry, indices into the [[particle]] list
  std::int64_t i = 0, j = 0;
  std::optional<double> k;             // defaults to [bond].k
  std::optional<double> eps_c;         // defaults to [bond].eps_c
};

struct PlateSpec {                     // one [[plate]] entry: particles moved as one rigid body
  std::string name;
  std::array<double, 4> region{0, 0, 0, 0};   // xmin, ymin, xmax, ymax (particles whose centre is inside)
  std::array<double, 2> velocity{0, 0};
  double ramp_time = 0.0;              // velocity ramps linearly from 0 over this time
  std::optional<double> pressure;      // normal stress along `normal`: force control across the plate
  std::optional<std::array<double, 2>> normal;  // direction the pressure pushes (normalised on input)
  std::optional<double> length;        // length the pressure acts on
  std::optional<double> mass;          // mass of the motion along normal (default: the particles')
  double damping = 0.0;                // viscous damping of that motion
};

struct LoadChange {                    // one [[stage.load]] entry
  std::string plate;                   // a plate's or a wall's name
  std::optional<std::array<double, 2>> velocity;
  double ramp_time = 0.0;
  std::optional<double> pressure;
};

enum class StageEnd { steps, settled, displacement };

struct StageSpec {                     // one [[stage]] entry
  std::string name;
  std::int64_t steps = 0;              // the stage's steps, or the most it may take
  StageEnd until = StageEnd::steps;
  double settle_speed = 1e-4;
  std::string plate;                   // until = displacement: whose travel ends the stage
  double displacement = 0;
  std::optional<double> viscosity;
  std::optional<std::int64_t> energy_interval, series_interval, snapshot_interval;
  std::vector<LoadChange> loads;
};

struct WallSpec {                      // one [[wall]] entry: a flat rigid wall of infinite mass
  std::string name;
  std::array<double, 2> point{0, 0};   // a point of the wall's line at t = 0
  std::array<double, 2> normal{0, 1};  // towards the particles it holds (normalised on input)
  std::array<double, 2> velocity{0, 0};
  std::optional<double> k;             // defaults to [contact].k
  std::optional<double> mu_s, mu_d;    // default to [friction]
  std::optional<double> pressure;      // force control along the normal
  std::optional<double> length, mass;  // of the pressure-controlled motion
  double damping = 0.0;
};

// Physical scales of a scenario with a [units] table (MODEL.md section 1, plane strain): r0 is the
// grain size, k = (8 sqrt(3)/15) E b, m = (sqrt(3)/2) rho r0^2 b, time sqrt(m/k).
struct UnitScales {
  bool physical = false;       // a [units] table was given
  double length = 1.0;         // m per r0
  double mass = 1.0;           // kg per m
  double stiffness = 1.0;      // N/m per k
  double time = 1.0;           // s per sqrt(m/k)
  double thickness = 1.0;      // m, the plane-strain slice
  bool output_si = false;      // [units] output = "SI": outputs converted back
  double energy() const { return stiffness * length * length; }  // J per k r0^2
};

// [waves]: a plane pulse in a strip periodic in y, sponges at both ends (experiment/waves.cpp).
struct WavesConfig {
  double pulse_width = 6.0;      // r0, Gaussian width of the initial displacement pulse
  double amplitude = 0.01;       // r0, its peak displacement (along x for P and y for S)
  double sponge_width = 60.0;    // r0, length of the absorbing layer at each end
  double sponge_damping = 0.25;  // viscosity at the outer edge of a sponge (rises as depth^2)
  std::int64_t receivers = 6;
};

// [elastic]: a block between closing frictionless plates (experiment/elastic.cpp).
struct ElasticConfig {
  double strain = 1e-3;          // axial strain the plates reach at the last step
  double gauge_margin = 0.25;    // gauge: particles this fraction of the block away from its edges
  double fit_from = 0.5;         // moduli fitted over samples after this fraction of the run
};

// [shear]: the stick-slip and gouge experiments (experiment/fault.cpp).
struct ShearConfig {
  std::string drive = "bottom", load = "top";  // plate names
  double slip_band = 2.0;              // particles this far from the interface measure the slip
  double event_threshold = 3.0;        // slip rate above this many times V: an event
  double merge_gap = 0.0;
  double steady_from = 0.5;
  double steady_tolerance = 0.1;        // gouge: halves of the steady part and its trend within this fraction
  double profile_bin = 0.5;
  bool bare_fault = false;             // gouge: also run the fault without its layer
};

enum class Boundary { free, periodic };

// [fracture]: a block between two plates glued to its end rows (experiment/fracture.cpp).
struct FractureConfig {
  double strain_rate = 4e-5;           // engineering strain rate of the block; > 0 compresses, < 0 pulls
  int plate_rows = 2;                  // rows glued to each plate
  double ramp_time = 50.0;             // the plate's speed ramps from 0 over this time
  double confining_pressure = 0.0;     // on the free sides (needs the pressure plates; 0 for now)
};

enum class FaultProfileKind { flat, sinusoids, self_affine };

struct FaultMode {                     // one [[fault.mode]] entry: h(x) += amplitude sin(2 pi x / wavelength + phase)
  double amplitude = 0;
  double wavelength = 0;               // must fit the periodic box: box length / wavelength an integer
  double phase_deg = 0;
};

// [fault]: the [lattice] split into a lower and an upper block along y = y0 + h(x), periodic in x.
struct FaultConfig {
  std::optional<double> y0;            // absent: the middle of the box in y
  FaultProfileKind profile = FaultProfileKind::flat;
  std::vector<FaultMode> modes;        // profile = "sinusoids"
  double hurst = 0.7;                  // profile = "self-affine": amplitudes ~ k^-(1/2 + H)
  double rms = 1.0;                    // rms of h over the box
  double min_wavelength = 4.0;
  std::optional<double> max_wavelength;  // absent: the box length
  double gouge_thickness = 0.0;        // unbonded band |y - y0 - h(x)| <= thickness / 2
};

enum class GrainSizeLaw { uniform, lognormal, powerlaw };
enum class GrainFill { block, gouge };

// [grains]: the lattice partitioned into contiguous grains grown from seeds (model/grains.cpp).
// Sizes are in particles, drawn from a discrete law on [min_size, max_size].
struct GrainConfig {
  GrainSizeLaw distribution = GrainSizeLaw::lognormal;
  double median = 20.0;                // lognormal: median size
  double sigma = 0.5;                  // lognormal: standard deviation of ln(size)
  double exponent = 2.0;               // powerlaw: P(size = s) ~ s^-exponent
  std::int64_t min_size = 3, max_size = 200;
  double aspect_max = 2.0;             // each grain grows as an ellipse of aspect ratio in [1, aspect_max]
  GrainFill fill = GrainFill::block;   // block: the lattice (outside any gouge band); gouge: the [fault] gouge band
  std::optional<std::array<double, 4>> region;  // only particles whose centre is inside (block fill)
  std::optional<double> intra_k, intra_eps_c;   // bonds inside a grain (absent: bond.k; unbreakable)
  std::optional<double> inter_k, inter_eps_c;   // bonds between grains (absent: bond.k, bond.eps_c)
  bool bonded_between = true;          // false: grains touch by repulsion and friction only
};

struct Config {
  std::string name = "scenario";
  std::uint64_t seed = 1;
  std::string model = "lsm";             // model: "lsm" or "dem" (the Cundall-Strack comparison model)
  DemParams dem;                         // [dem]; dem.on follows model

  std::optional<LatticeConfig> lattice;  // [lattice]; absent when particles are listed explicitly
  std::optional<PackingConfig> packing;  // [packing]: the random lattice
  std::optional<ImportConfig> imported;  // [import]: particles and bonds from a file
  std::vector<ParticleSpec> particles;   // [[particle]]
  std::vector<BondSpec> bonds;           // [[bond]]
  std::optional<FaultConfig> fault;      // [fault]; absent: the lattice is one block
  std::optional<GrainConfig> grains;     // [grains]; absent: no grains (every particle's grain is -1)

  Boundary boundary_x = Boundary::free;  // [boundary] x
  Boundary boundary_y = Boundary::free;  // [boundary] y
  // [boundary] box = [xmin, ymin, xmax, ymax]; required for a periodic direction unless a lattice
  // gives it (a periodic lattice's box is nx*r0 by ny*r0*sqrt(3)/2).
  std::optional<std::array<double, 4>> box;

  double bond_k = 1.0;                   // [bond] k
  double bond_eps_c = unbreakable;       // [bond] eps_c (absent: bonds never break)
  bool lattice_bonds = true;             // [bond] lattice: bond every nearest-neighbour pair
  // [bond] weibull_shape m: eps_c of each bond drawn from a Weibull law of shape m whose mean is
  // bond.eps_c (absent: every bond has eps_c exactly).
  std::optional<double> bond_weibull_shape;
  double contact_k = 1.0;                // [contact] k, unbonded repulsion

  double mu_s = 0.0;                     // [friction] mu_s (mu sets both)
  double mu_d = 0.0;                     // [friction] mu_d
  double friction_tolerance = 1e-10;     // [friction] tolerance, end-velocity tolerance of the solve
  std::int64_t friction_max_sweeps = 1000;  // [friction] max_sweeps
  double friction_relaxation = 1.5;       // [friction] relaxation
  std::int64_t friction_relaxation_after = 8;  // [friction] relaxation_after
  std::int64_t friction_polish_max = 65536;  // [friction] polish_max (0: never polish)
  std::int64_t friction_replicate_at_most = 32768;  // [friction] mpi_replicate_at_most
  std::vector<WallSpec> walls;           // [[wall]]

  double viscosity = 0.0;                // [viscosity] nu
  std::array<double, 2> gravity{0, 0};   // [gravity] g

  double dt = 0.2;                       // [time] dt
  std::int64_t steps = 1000;             // [time] steps
  bool adaptive = false;                 // [time] adaptive: dt = min(dt, alpha r0 / max |v|)
  double dt_alpha = 0.01;                // [time] alpha
  double dt_min = 1e-4;                  // [time] dt_min, floor of the adaptive step
  double refine_fraction = 0.0;          // [time] refine_fraction: halve dt when more contacts change state

  double initial_velocity_rms = 0.0;     // [initial] velocity_rms (random, zero net momentum)

  std::array<double, 3> cell_strain{0, 0, 0};       // [cell] strain = [exx, eyy, exy], applied at start
  std::array<double, 3> cell_strain_rate{0, 0, 0};  // [cell] strain_rate, per unit time

  std::vector<PlateSpec> plates;                    // [[plate]]
  std::vector<StageSpec> stages;                    // [[stage]]; empty: one stage of time.steps

  double skin = 0.3;                     // [neighbour] skin
  std::string sort = "auto";             // [neighbour] sort: auto, never, always (StepParams::sort)
  std::string sort_order = "rows";       // [neighbour] sort_order: rows, hilbert, grid
  std::array<int, 2> sort_grid{1, 1};    // [neighbour] grid: the grid order's tiles
  std::int64_t energy_interval = 100;    // [output] energy_interval, steps between energy.csv rows
  std::int64_t series_interval = 100;    // [output] series_interval, steps between series.csv rows
  std::string experiment = "none";       // [experiment] type
  FractureConfig fracture;               // [fracture]
  std::int64_t snapshot_interval = 0;    // [output] snapshot_interval, steps between VTK snapshots (0: none)
  double progress_seconds = 3.0;         // [output] progress: seconds between progress lines (0: none)
  double overlap_tolerance = 0.05;       // [check] overlap: largest allowed (R_i+R_j-r)/(R_i+R_j)
  double runaway_factor = 0.5;           // [check] runaway: balance error that stops the run
  std::int64_t checkpoint_interval = 0;  // [output] checkpoint_interval, steps between checkpoints (0: none)

  WavesConfig waves;                     // [waves]
  ElasticConfig elastic;                 // [elastic]
  ShearConfig shear;                     // [shear]

  UnitScales units;                      // [units]
  std::string resolved_toml;             // the scenario as resolved (defaults filled), for provenance
  // A run made in code from another scenario (dem-compare's runs, a gouge's bare-fault companion)
  // has no resolved scenario of its own: its provenance names what made it and that scenario.
  std::string made_by;
  std::string made_from_toml;
};

}  // namespace lsm
