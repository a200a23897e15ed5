#include "lsm/scenario/schema.hpp"

#include <fmt/format.h>

#include <utility>

namespace lsm {

std::string_view KeyDef::section() const {
  const auto dot = path.rfind('.');
  return dot == std::string::npos ? std::string_view{} : std::string_view(path).substr(0, dot);
}

std::string_view KeyDef::name() const {
  const auto dot = path.rfind('.');
  return dot == std::string::npos ? std::string_view(path) : std::string_view(path).substr(dot + 1);
}

namespace {

// Builder so that each schema row reads as one line: number("time.dt", ...).above(0).
struct Key {
  KeyDef def;
  Key& above(double v) { def.min = Limit{v, false}; return *this; }
  Key& at_least(double v) { def.min = Limit{v, true}; return *this; }
  Key& at_most(double v) { def.max = Limit{v, true}; return *this; }
  Key& below(double v) { def.max = Limit{v, false}; return *this; }
  Key& required() {
    def.presence = Presence::required;
    def.default_text.clear();
    return *this;
  }
  Key& absent_means(std::string meaning) {
    def.presence = Presence::optional;
    def.default_text = std::move(meaning);
    return *this;
  }
  operator KeyDef() const { return def; }  // NOLINT: implicit by design, for the table below
};

Key make(std::string path, KeyType type, std::string unit, std::string def, std::string doc) {
  Key k;
  k.def.path = std::move(path);
  k.def.type = type;
  k.def.unit = std::move(unit);
  k.def.default_text = std::move(def);
  k.def.doc = std::move(doc);
  return k;
}
Key integer(std::string p, std::string unit, std::string def, std::string doc) {
  return make(std::move(p), KeyType::integer, std::move(unit), std::move(def), std::move(doc));
}
Key number(std::string p, std::string unit, std::string def, std::string doc) {
  return make(std::move(p), KeyType::floating, std::move(unit), std::move(def), std::move(doc));
}
Key numbers(std::string p, std::size_t n, std::string unit, std::string def, std::string doc) {
  Key k = make(std::move(p), KeyType::float_array, std::move(unit), std::move(def), std::move(doc));
  k.def.length = n;
  return k;
}
Key text(std::string p, std::string def, std::string doc) {
  return make(std::move(p), KeyType::string, "-", std::move(def), std::move(doc));
}
Key flag(std::string p, std::string def, std::string doc) {
  return make(std::move(p), KeyType::boolean, "-", std::move(def), std::move(doc));
}
Key choice(std::string p, std::vector<std::string> choices, std::string def, std::string doc) {
  Key k = make(std::move(p), KeyType::choice, "-", std::move(def), std::move(doc));
  k.def.choices = std::move(choices);
  return k;
}

// Units, spelled once. Model units: r0 = 1, m = 1, k = 1.
constexpr const char* length = "r0";
constexpr const char* mass = "m";
constexpr const char* stiffness = "k";
constexpr const char* time_unit = "sqrt(m/k)";
constexpr const char* velocity = "r0/sqrt(m/k)";
constexpr const char* rate = "1/sqrt(m/k)";
constexpr const char* acceleration = "k r0/m";
constexpr const char* damping = "sqrt(k m)";
constexpr const char* stress2d = "k";  // force per unit length of a 2D slice: k r0 / r0
constexpr const char* none = "-";

struct SectionDoc {
  std::string_view section;
  std::string_view doc;
};

// One line per section for the Markdown reference.
constexpr SectionDoc section_docs[] = {
    {"", "Keys outside any table."},
    {"lattice",
     "A triangular lattice of identical particles, rows along the first bond direction. "
     "Give either this table or [[particle]] entries, not both; an empty [lattice] uses the defaults."},
    {"packing",
     "The random lattice (MODEL.md section 1): a dense random packing of discs with radii in a range, filling a region (walled along free boundaries, periodic along periodic ones; the region is then the cell), relaxed until no pair overlaps more than `overlap`, and bonded to its nearest neighbours: every pair whose gap r - R_i - R_j is below `bond_gap`, then the next-closest pairs until the mean coordination reaches `coordination` (central springs at 4 are nearly floppy). Each bond rests at its length at creation; a broken pair touches at min(R_i + R_j, bond r0). Deterministic from the seed. Give one of [lattice], [packing], [import] or [[particle]]."},
    {"import",
     "Particles and bonds read from a file. format = \"esys\": an ESyS-Particle geometry file (LSMGeometry 1.2: BoundingBox, PeriodicBoundaries, Dimension 2D, the particle block `x y z radius id tag`, the BeginConnect block `id1 id2 tag`); tag becomes the particle's tags. format = \"csv\": a header naming the columns x, y, radius and optionally mass, vx, vy, tags, id, then one particle per line; bonds in the same file after a line `bonds` with columns i, j (particle ids, or row numbers from 0 without an id column). Bonds rest at their length in the file. A malformed file stops with its name and line number."},
    {"particle[]", "One entry per particle, for scenarios that list their particles explicitly."},
    {"bond", "Properties shared by all bonds."},
    {"bond.pair[]", "One entry per bond between listed particles (indices into [[particle]], from 0)."},
    {"fault", "A fault: the [lattice] split into two blocks along the rough interface y = y0 + h(x), h periodic over the box (boundary.x = \"periodic\", boundary.y = \"free\"). Bonds that cross it are removed, so the blocks touch by repulsion and friction only. Particles are tagged: bit 28 lower block, bit 29 upper block, bit 30 gouge (unbonded)."},
    {"fault.mode[]", "One sinusoid of a profile = \"sinusoids\" fault: h(x) += amplitude sin(2 pi x / wavelength + phase)."},
    {"grains", "Grains (MODEL.md section 6): the lattice, or the gouge band of a [fault], cut into contiguous grains grown from seeds, with sizes (in particles) drawn from the seed. Bonds inside a grain and between grains get their own stiffness and strength. Each particle's grain id (-1: none) is in the snapshots; grains.csv gives each grain's size, centre of mass, rotation and angular velocity and whether it has broken apart."},
    {"boundary", "Boundary conditions of the simulation cell."},
    {"dem", "The comparison model (model = \"dem\", MODEL.md section 7): Cundall-Strack discs that turn (moment of inertia m R^2 / 2). Touching unbonded pairs (and walls) push with a normal spring kn and hold with an incremental shear spring ks at the contact point, capped at mu times the normal force (its slip is heat). Bonds (made as for the lattice solid model) are parallel bonds: normal kn, shear ks and moment stiffness bending * kn * w^2 / 12 (w = 2 min(R_i, R_j)); one breaks when (sigma / tensile)^2 + (tau / shear)^2 >= 1, sigma = F_n / w + 6 |M| / w^2 the section's largest tensile stress, tau = |F_s| / w. bond.k, bond.eps_c, contact.k and the grains' bond stiffnesses are not used by the DEM."},
    {"contact", "Repulsion between touching particles that are not bonded."},
    {"friction", "Intrinsic (Coulomb) friction between touching unbonded particles, solved exactly at each half step."},
    {"wall[]", "Flat rigid walls of infinite mass: they push with the repulsion law and hold with the friction law."},
    {"viscosity", "Viscous damping."},
    {"gravity", "Uniform body acceleration."},
    {"time", "Time integration."},
    {"initial", "Initial conditions."},
    {"cell", "Homogeneous deformation of the cell."},
    {"plate[]", "Driving plates (MODEL.md section 5): groups of particles moved as one rigid body, at an imposed velocity, or under a constant pressure along their normal (as a rigid body of a set mass, optionally damped), or both (velocity along the plate, pressure across it). Their work is booked in `work`; plates.csv gives their position, velocity and force."},
    {"stage[]", "The run as a list of stages, run in order (for example: consolidate under pressure until settled, then shear for a set displacement). With stages, time.steps is not used."},
    {"stage[].load[]", "Changes of a plate's or wall's loading at the start of its stage."},
    {"neighbour", "Neighbour (Verlet) list."},
    {"experiment", "Which experiment the run is: it chooses the series, files and figures the run writes (EXPERIMENTS.md)."},
    {"fracture", "The fracture experiment: the lowest and highest plate_rows rows of the block are glued to rigid plates, the bottom one held, the top one driven at a constant strain rate."},
    {"output", "What is written during the run."},
    {"check", "Sanity checks that stop a run which has gone wrong."},
    {"waves", "The waves experiment (experiment.type = \"waves\"): a plane pulse in a strip of regular lattice periodic in y, absorbing sponges at both ends, receivers recording seismograms; scale it with lattice.nx (time.steps must let the S pulse pass the farthest receiver: the error says how many)."},
    {"shear", "The stick-slip and gouge experiments (experiment.type = \"stick-slip\" or \"gouge\"): a [fault] between two blocks, a driven plate and a loaded plate; stresses on the fault, its slip from particle displacements, the event catalogue (events.csv), the size exponent; for a gouge, the velocity profile (profile.csv) and its width."},
    {"elastic", "The elastic experiment (experiment.type = \"elastic\"): a block between two frictionless plates closing slowly (with [viscosity]) to a small strain; Young's modulus and Poisson's ratio (2D) from the plate force and an interior strain gauge. Without [[wall]] entries the experiment makes the plates; otherwise it uses the two walls given."},
    {"units", "Physical scales. With this table, any float key may be written with its unit, as a string such as \"0.5 mm/s\" or \"2 ms\", and is converted once to model units (MODEL.md section 1, plane strain: r0 = grain_size, k = (8 sqrt(3)/15) E b, m = (sqrt(3)/2) rho r0^2 b). Units: m, mm, um, km; s, ms, us; m/s, mm/s, um/s; N/m, kN/m, MN/m, GN/m; kg, g; 1/s; m/s^2; kg/s."},
};

}  // namespace

const std::vector<KeyDef>& scenario_schema() {
  static const std::vector<KeyDef> schema = {
      text("name", "", "run name, used to label output").absent_means("file name stem"),
      integer("seed", none, "1", "random seed (initial velocities, bond-strength disorder, fault profile, random packing, grains)").at_least(0),
      choice("model", {"lsm", "dem"}, "\"lsm\"", "lsm: the lattice solid model; dem: the Cundall-Strack comparison model ([dem])"),

      number("dem.kn", stiffness, "1.0", "normal stiffness of DEM contacts and bonds").above(0),
      number("dem.ks", stiffness, "0.5", "shear stiffness of DEM contacts and bonds").at_least(0),
      number("dem.mu", none, "", "Coulomb cap of a contact's shear spring (and a wall's, unless wall[].mu_d)").at_least(0).absent_means("friction.mu_d"),
      number("dem.bending", none, "1.0", "bond moment stiffness in units of kn w^2 / 12").at_least(0),
      number("dem.tensile", stress2d, "", "tensile strength of a parallel bond").above(0).absent_means("none (unbreakable)"),
      number("dem.shear", stress2d, "", "shear strength of a parallel bond").above(0).absent_means("dem.tensile"),

      integer("lattice.nx", none, "16", "particles per row").at_least(1).at_most(10'000'000),
      integer("lattice.ny", none, "16", "number of rows").at_least(1).at_most(10'000'000),
      number("lattice.spacing", length, "1.0", "nearest-neighbour distance").above(0),
      number("lattice.angle", "degree", "0.0", "direction of the first bond, counter-clockwise from +x"),
      number("lattice.mass", mass, "1.0", "mass of every particle").above(0),
      numbers("lattice.origin", 2, length, "[0.0, 0.0]", "position [x, y] of the first particle"),
      numbers("lattice.region", 4, length, "",
              "[xmin, ymin, xmax, ymax]: fill this rectangle with the lattice (any angle; sites of the lattice "
              "through origin whose centre is inside); nx and ny are then not used")
          .absent_means("nx by ny rows from origin"),

      choice("packing.type", {"random"}, "\"random\"", "how the packing is made: random discs relaxed apart"),
      numbers("packing.region", 4, length, "", "[xmin, ymin, xmax, ymax] filled by the packing").required(),
      numbers("packing.radius", 2, length, "[0.4, 0.6]", "[smallest, largest] radius").above(0),
      choice("packing.distribution", {"uniform", "log-uniform"}, "\"uniform\"", "distribution of the radii in their range"),
      number("packing.solid_fraction", none, "0.84",
             "target area of the discs over the region's (about 0.84 is the densest a random packing reaches; above, the discs shrink until they fit)")
          .above(0.1).at_most(0.9),
      number("packing.overlap", none, "0.01", "largest overlap (R_i+R_j-r)/(R_i+R_j) of any pair after the relaxation").above(0).at_most(0.1),
      number("packing.bond_gap", length, "0.05", "bond every pair whose gap r - R_i - R_j is below this"),
      number("packing.coordination", none, "5.5",
             "then bond the next-closest pairs until the mean coordination (2 bonds / particles) reaches this (0: bond_gap alone)")
          .at_least(0).at_most(8),
      number("packing.mass", mass, "1.0", "mass of a disc of radius 1/2; a disc of radius R has mass * (2R)^2").above(0),
      integer("packing.max_iterations", none, "20000", "iterations of the relaxation at most").at_least(1),
      number("packing.angle", "degree", "",
             "cut the region from a larger packing (a square holding it at any angle, plus 4 radii) turned by this angle "
             "about the region's centre, so the same seed gives the same packing at every angle and no wall layering is left "
             "at the edges (free boundaries only)")
          .absent_means("not turned: the packing fills the region between walls"),

      text("import.file", "", "the file, relative to the scenario file").required(),
      choice("import.format", {"csv", "esys"}, "", "file format").absent_means("from the extension: .csv is csv, .geo is esys"),
      number("import.mass", mass, "1.0", "mass of a disc of radius 1/2 when the file gives none; a disc of radius R has mass * (2R)^2").above(0),
      number("import.bond_gap", length, "", "also bond every pair whose gap r - R_i - R_j is below this")
          .absent_means("only the file's bonds"),

      number("particle[].x", length, "", "x of the centre").required(),
      number("particle[].y", length, "", "y of the centre").required(),
      number("particle[].vx", velocity, "0.0", "initial x velocity"),
      number("particle[].vy", velocity, "0.0", "initial y velocity"),
      number("particle[].radius", length, "0.5", "radius").above(0),
      number("particle[].mass", mass, "1.0", "mass").above(0),
      integer("particle[].tags", none, "0", "32 user bit flags carried with the particle")
          .at_least(0)
          .at_most(4294967295.0),

      number("bond.k", stiffness, "1.0", "stiffness of every bond").above(0),
      number("bond.eps_c", none, "", "critical strain at which a bond breaks")
          .above(0)
          .absent_means("none (unbreakable)"),
      flag("bond.lattice", "true", "bond every nearest-neighbour pair of the [lattice], or the neighbours of the [packing]"),
      number("bond.weibull_shape", none, "",
             "Weibull shape m of the bonds' eps_c, drawn from the seed with mean bond.eps_c "
             "(scale eps_c / Gamma(1 + 1/m))")
          .above(0)
          .absent_means("none (every bond has bond.eps_c)"),

      integer("bond.pair[].i", none, "", "index of the first particle").required().at_least(0),
      integer("bond.pair[].j", none, "", "index of the second particle").required().at_least(0),
      number("bond.pair[].k", stiffness, "", "stiffness of this bond").above(0).absent_means("bond.k"),
      number("bond.pair[].eps_c", none, "", "critical strain of this bond")
          .above(0)
          .absent_means("bond.eps_c"),

      number("fault.y0", length, "", "mean height of the interface y = y0 + h(x)")
          .absent_means("the middle of the box in y"),
      choice("fault.profile", {"flat", "sinusoids", "self-affine"}, "\"flat\"",
             "h(x): 0, the sum of the [[fault.mode]] sinusoids, or random self-affine from the seed"),
      number("fault.hurst", none, "0.7", "Hurst exponent H of a self-affine profile (amplitudes ~ k^-(1/2+H))")
          .above(0)
          .at_most(1),
      number("fault.rms", length, "1.0", "rms height of a self-affine profile").at_least(0),
      number("fault.min_wavelength", length, "4.0", "shortest wavelength of a self-affine profile").above(0),
      number("fault.max_wavelength", length, "", "longest wavelength of a self-affine profile")
          .above(0)
          .absent_means("the box length"),
      number("fault.gouge_thickness", length, "0.0",
             "particles within this vertical band around the interface are unbonded (a gouge layer)")
          .at_least(0),

      number("fault.mode[].amplitude", length, "", "amplitude of this sinusoid").required(),
      number("fault.mode[].wavelength", length, "", "wavelength; the box length must be a whole number of them")
          .required()
          .above(0),
      number("fault.mode[].phase", "degree", "0.0", "phase at x = 0"),

      choice("grains.distribution", {"uniform", "lognormal", "powerlaw"}, "\"lognormal\"",
             "law of the grain sizes (particles per grain) on [min_size, max_size]: uniform, discretised log-normal, or P(s) ~ s^-exponent"),
      number("grains.median", none, "20.0", "lognormal: median grain size, in particles").above(0),
      number("grains.sigma", none, "0.5", "lognormal: standard deviation of ln(size)").above(0),
      number("grains.exponent", none, "2.0", "powerlaw: P(size = s) proportional to s^-exponent (fractal gouge: about 1.3 to 2)").at_least(0),
      integer("grains.min_size", none, "3", "smallest grain drawn, in particles").at_least(1),
      integer("grains.max_size", none, "200", "largest grain drawn, in particles").at_least(1),
      number("grains.aspect_max", none, "2.0", "each grain grows from its seed as an ellipse of aspect ratio drawn in [1, aspect_max], at a random angle").at_least(1),
      choice("grains.fill", {"block", "gouge"}, "\"block\"",
             "what is cut into grains: the lattice (outside any gouge band), or the [fault] gouge band (never bonded to the blocks)"),
      numbers("grains.region", 4, length, "", "[xmin, ymin, xmax, ymax]: only particles whose centre is inside are cut into grains (fill = \"block\")")
          .absent_means("all of the lattice"),
      number("grains.intra_k", stiffness, "", "stiffness of bonds inside a grain").above(0).absent_means("bond.k"),
      number("grains.intra_eps_c", none, "", "critical strain (mean, with bond.weibull_shape) of bonds inside a grain")
          .above(0).absent_means("none (unbreakable)"),
      number("grains.inter_k", stiffness, "", "stiffness of bonds between grains (and between a grain and the rest)").above(0).absent_means("bond.k"),
      number("grains.inter_eps_c", none, "", "critical strain (mean) of bonds between grains").above(0).absent_means("bond.eps_c"),
      flag("grains.bonded_between", "true", "bond neighbouring grains (false: a gouge, grains touch by repulsion and friction only)"),

      choice("boundary.x", {"free", "periodic"}, "\"free\"", "boundary condition in x"),
      choice("boundary.y", {"free", "periodic"}, "\"free\"", "boundary condition in y"),
      numbers("boundary.box", 4, length, "",
              "cell [xmin, ymin, xmax, ymax]; needed for a periodic direction without [lattice]")
          .absent_means("none (from the lattice)"),

      number("contact.k", stiffness, "1.0", "stiffness of the repulsion between unbonded particles")
          .above(0),

      number("friction.mu", none, "0.0", "friction coefficient: sets mu_s and mu_d").at_least(0),
      number("friction.mu_s", none, "", "static friction coefficient").at_least(0).absent_means("friction.mu"),
      number("friction.mu_d", none, "", "dynamic friction coefficient (<= mu_s)").at_least(0).absent_means("friction.mu"),
      number("friction.tolerance", velocity, "1e-10", "tolerance of the solve on end velocities").above(0),
      integer("friction.max_sweeps", none, "1000", "Gauss-Seidel sweeps per solve before it counts as not converged").at_least(1),
      number("friction.relaxation", none, "1.5", "over-relaxation omega of the Gauss-Seidel sweeps of a solve after its first `relaxation_after` (1: plain Gauss-Seidel; below 2); the same solution to the tolerance, in fewer sweeps where large held clusters crawl").at_least(1).below(2),
      integer("friction.relaxation_after", none, "8", "sweeps of a solve's pass before over-relaxation starts").at_least(0),
      integer("friction.polish_max", none, "65536", "exact solve of the held contacts when there are at most this many (0: never)").at_least(0),
      integer("friction.mpi_replicate_at_most", none, "32768", "under MPI, every rank solves the whole friction problem when there are at most this many contacts times the sweeps the recent solves took (no messages inside the solve); above, the ranks share it (0: always shared); the same results either way").at_least(0),

      text("wall[].name", "", "label of the wall in output").required(),
      numbers("wall[].point", 2, length, "", "a point [x, y] of the wall's line at t = 0").required(),
      numbers("wall[].normal", 2, none, "", "normal [nx, ny] pointing towards the particles").required(),
      numbers("wall[].velocity", 2, velocity, "[0.0, 0.0]", "velocity [vx, vy] of the wall"),
      number("wall[].k", stiffness, "", "stiffness of the wall's repulsion").above(0).absent_means("contact.k"),
      number("wall[].mu_s", none, "", "static friction with the wall").at_least(0).absent_means("friction.mu_s"),
      number("wall[].mu_d", none, "", "dynamic friction with the wall").at_least(0).absent_means("friction.mu_d"),
      number("wall[].pressure", stress2d, "", "normal stress pushing the wall along its normal: its motion along the normal is then that of a rigid body of mass `mass`")
          .at_least(0).absent_means("none: the wall moves at its velocity"),
      number("wall[].length", length, "", "length the pressure acts on (force = pressure x length)")
          .above(0).absent_means("the periodic box length along the wall; needed otherwise"),
      number("wall[].mass", mass, "", "mass of the wall's motion along its normal").above(0).absent_means("needed with a pressure"),
      number("wall[].damping", damping, "0.0", "viscous damping of the wall's motion along its normal").at_least(0),

      number("viscosity.nu", damping, "0.0", "damping force per unit velocity").at_least(0),

      numbers("gravity.g", 2, acceleration, "[0.0, 0.0]", "acceleration [gx, gy] of every particle"),

      number("time.dt", time_unit, "0.2", "time step").above(0),
      integer("time.steps", none, "1000", "number of time steps").at_least(0),
      flag("time.adaptive", "false", "adapt the step: dt_n = min(dt, alpha r0 / max |v|); dt is then dt_max"),
      number("time.alpha", none, "0.01", "largest move per step, in r0, of the adaptive step").above(0),
      number("time.dt_min", time_unit, "1e-4", "smallest adaptive step").above(0),
      number("time.refine_fraction", none, "0.0", "halve the adaptive step while more than this fraction of contacts change state in a step (0: off)").at_least(0).at_most(1),

      number("initial.velocity_rms", velocity, "0.0",
             "rms of random initial velocities (zero net momentum)")
          .at_least(0),

      numbers("cell.strain", 3, none, "[0.0, 0.0, 0.0]", "strain [exx, eyy, exy] applied at the start (exy must be 0 for now)"),
      numbers("cell.strain_rate", 3, rate, "[0.0, 0.0, 0.0]", "engineering strain rate [exx, eyy, exy] of a periodic direction (exy must be 0 for now)"),

      text("plate[].name", "", "label of the plate in output (plates.csv, stages)").required(),
      numbers("plate[].region", 4, length, "",
              "[xmin, ymin, xmax, ymax]: the particles whose centre is inside move as one rigid body")
          .required(),
      numbers("plate[].velocity", 2, velocity, "[0.0, 0.0]",
              "imposed velocity [vx, vy]; with a pressure, only its part along the plate (across `normal`)"),
      number("plate[].ramp_time", time_unit, "0.0", "the velocity ramps linearly from rest over this time")
          .at_least(0),
      number("plate[].pressure", stress2d, "", "normal stress on the plate along `normal`: its motion along `normal` is then that of one rigid body under this load and the sample's forces")
          .at_least(0).absent_means("none: the velocity is imposed in both directions"),
      numbers("plate[].normal", 2, none, "", "direction [nx, ny] in which the pressure pushes the plate (towards the sample)")
          .absent_means("needed with a pressure"),
      number("plate[].length", length, "", "length the pressure acts on (force = pressure x length)")
          .above(0).absent_means("the periodic box length along the plate, else the plate's extent plus one spacing"),
      number("plate[].mass", mass, "", "mass of the plate's rigid-body motion along `normal`")
          .above(0).absent_means("the sum of its particles' masses"),
      number("plate[].damping", damping, "0.0", "viscous damping of the plate's motion along `normal`").at_least(0),

      text("stage[].name", "", "label of the stage (progress lines, series)").required(),
      integer("stage[].steps", "steps", "", "steps of the stage; with `until`, the most it may take").at_least(1).required(),
      choice("stage[].until", {"steps", "settled", "displacement"}, "\"steps\"",
             "what ends the stage: its steps; the pressure-controlled plates at rest (settled); or a plate's travel (displacement)"),
      number("stage[].settle_speed", velocity, "1e-4",
             "until = settled: ends once the pressure-controlled plates' normal speed and the rms particle speed are below this")
          .above(0),
      text("stage[].plate", "", "until = displacement: the plate (or wall) whose travel ends the stage").absent_means("none"),
      number("stage[].displacement", length, "", "until = displacement: the travel of `plate` in this stage that ends it")
          .above(0).absent_means("none"),
      number("stage[].viscosity", damping, "", "viscosity.nu from the start of this stage").at_least(0).absent_means("unchanged"),
      integer("stage[].energy_interval", "steps", "", "output.energy_interval in this stage").at_least(1).absent_means("unchanged"),
      integer("stage[].series_interval", "steps", "", "output.series_interval in this stage").at_least(1).absent_means("unchanged"),
      integer("stage[].snapshot_interval", "steps", "", "output.snapshot_interval in this stage (0: none)").at_least(0).absent_means("unchanged"),

      text("stage[].load[].plate", "", "the plate or wall whose loading changes at the start of the stage").required(),
      numbers("stage[].load[].velocity", 2, velocity, "", "new imposed velocity [vx, vy], reached over ramp_time from the current one")
          .absent_means("unchanged"),
      number("stage[].load[].ramp_time", time_unit, "0.0", "time over which the velocity changes").at_least(0),
      number("stage[].load[].pressure", stress2d, "", "new pressure (the plate's `normal` must be set)")
          .at_least(0).absent_means("unchanged"),

      number("neighbour.skin", length, "0.3", "extra distance kept in the neighbour list").above(0),
      choice("neighbour.sort", {"auto", "never", "always"}, "\"auto\"",
             "renumber the particles in space at a neighbour rebuild: once their order has scattered "
             "(auto), never, or at every rebuild; keeps memory access and each MPI rank's region compact"),
      choice("neighbour.sort_order", {"rows", "hilbert", "grid"}, "\"rows\"",
             "the order a renumbering gives: rows of cells along the box's shorter side (fastest on one core; "
             "ranks own strips), a Hilbert curve (ranks own compact patches: shorter boundaries on many ranks) "
             "or the tiles of neighbour.grid one after the other (ranks own its sub-domains); with sort = auto "
             "the model also starts along the curve or the grid"),
      numbers("neighbour.grid", 2, none, "[0, 0]",
              "sub-domains [px, py] of sort_order = \"grid\" (whole numbers >= 1, px py <= 65536), required "
              "with it: px py ranks then own one each; a serial run sorts alike and writes the same files"),

      choice("experiment.type", {"none", "waves", "elastic", "fracture", "stick-slip", "gouge", "dem-compare"}, "\"none\"",
             "the experiment: its series.csv, extra files and summary figures"),
      number("fracture.strain_rate", rate, "4e-5",
             "engineering strain rate of the block between the plates (> 0 compresses, < 0 pulls)"),
      integer("fracture.plate_rows", none, "2", "rows of particles glued to each plate").at_least(1).at_most(1000),
      number("fracture.ramp_time", time_unit, "50.0", "the top plate's speed ramps from 0 over this time").at_least(0),
      number("fracture.confining_pressure", stiffness, "0.0",
             "pressure on the free sides, through frictionless walls under that load (0: free sides)").at_least(0),

      integer("output.energy_interval", "steps", "100", "steps between rows of energy.csv").at_least(1),
      integer("output.series_interval", "steps", "", "steps between rows of series.csv and plates.csv")
          .at_least(1).absent_means("output.energy_interval"),
      integer("output.snapshot_interval", "steps", "0",
              "steps between particle snapshots (snapshots/*.vtu, particles.pvd; 0: none)")
          .at_least(0),
      number("output.progress", "s", "3.0", "wall-clock seconds between progress lines (0: none)")
          .at_least(0),
      integer("output.checkpoint_interval", "steps", "0",
              "steps between checkpoints (checkpoint.lsmc, for lsm resume; 0: none)")
          .at_least(0),

      number("units.youngs_modulus", "Pa", "", "Young's modulus E of the rock (3D)").above(0).absent_means("none (model units)"),
      number("units.density", "kg/m^3", "", "density rho of the rock").above(0).absent_means("none (model units)"),
      number("units.grain_size", "m", "", "size of a particle: the physical r0").above(0).absent_means("none (model units)"),
      number("units.thickness", "m", "", "thickness b of the plane-strain slice").above(0).absent_means("units.grain_size"),
      choice("units.output", {"model", "SI"}, "\"model\"", "units of energy.csv and summary.json"),

      number("waves.pulse_width", length, "6.0", "Gaussian width of the initial displacement pulse").above(0),
      number("waves.amplitude", length, "0.01", "peak displacement of the pulse, along x (P) and y (S)").above(0),
      number("waves.sponge_width", length, "60.0", "length of the absorbing layer at each end of the strip").above(0),
      number("waves.sponge_damping", damping, "0.25", "viscosity at the outer edge of a sponge (rising as depth squared)").at_least(0),
      integer("waves.receivers", none, "6", "receivers, equally spaced between the source and the far sponge").at_least(2).at_most(1000),

      number("elastic.strain", none, "1e-3", "axial strain the plates reach at the last step (plates made by the experiment)").above(0).at_most(0.1),
      number("elastic.gauge_margin", none, "0.25", "the strain gauge takes particles at least this fraction of the block away from plates and sides").at_least(0).at_most(0.45),
      number("elastic.fit_from", none, "0.5", "moduli are fitted over the samples after this fraction of the run").at_least(0).at_most(0.95),

      text("shear.drive", "\"bottom\"", "the plate driven along the fault (its x velocity is the drive speed V)"),
      text("shear.load", "\"top\"", "the plate that carries the normal load; its force gives the shear and normal stress on the fault"),
      number("shear.slip_band", length, "2.0", "fault slip: mean x displacement of the block particles within this distance below the interface minus those above").above(0),
      number("shear.event_threshold", none, "3.0", "an event: the fault slips faster than this many times the drive speed V").above(0),
      number("shear.merge_gap", time_unit, "0.0", "quiet gaps shorter than this join two slipping stretches into one event").at_least(0),
      number("shear.steady_from", none, "0.5", "the steady state: the shearing samples after this fraction of them (friction_steady, the velocity profile)").at_least(0).at_most(0.95),
      number("shear.steady_tolerance", none, "0.1", "gouge: the friction is steady when the means of the two halves of the steady part differ by less than this fraction of its mean, and so does its linear trend across it").above(0),
      number("shear.profile_bin", length, "0.5", "bin height of the velocity profile across the fault").above(0),
      flag("shear.bare_fault", "false", "gouge: also run the same fault without its gouge layer (folder bare_fault/) and report its friction beside the gouge's"),

      number("check.overlap", none, "0.05", "largest allowed overlap (R_i+R_j-r)/(R_i+R_j)").at_least(0),
      number("check.runaway", none, "0.5", "relative energy-balance error that stops the run").above(0),
  };
  return schema;
}

const KeyDef* find_key(std::string_view path) {
  for (const KeyDef& key : scenario_schema())
    if (key.path == path) return &key;
  return nullptr;
}

std::string describe_type(const KeyDef& key) {
  switch (key.type) {
    case KeyType::integer: return "integer";
    case KeyType::floating: return "float";
    case KeyType::string: return "string";
    case KeyType::boolean: return "bool";
    case KeyType::float_array: return fmt::format("float[{}]", key.length);
    case KeyType::choice: return "enum";
  }
  return "?";
}

std::string describe_allowed(const KeyDef& key) {
  if (key.type == KeyType::choice) {
    std::string out;
    for (std::size_t i = 0; i < key.choices.size(); ++i) {
      if (i > 0) out += i + 1 == key.choices.size() ? " or " : ", ";
      out += fmt::format("\"{}\"", key.choices[i]);
    }
    return out;
  }
  const auto lower = [](const Limit& l) { return fmt::format("{} {}", l.inclusive ? ">=" : ">", l.value); };
  const auto upper = [](const Limit& l) { return fmt::format("{} {}", l.inclusive ? "<=" : "<", l.value); };
  if (key.min && key.max) return lower(*key.min) + " and " + upper(*key.max);
  if (key.min) return lower(*key.min);
  if (key.max) return upper(*key.max);
  return "any";
}

std::string describe_default(const KeyDef& key) {
  return key.presence == Presence::required ? "required" : key.default_text;
}

std::string schema_markdown() {
  std::string out =
      "# Scenario keys\n"
      "\n"
      "A scenario is a TOML file; this is every key it may contain. Unknown keys, wrong types and\n"
      "out-of-range values are errors. Any key outside an array of tables can be overridden on the\n"
      "command line as `section.key=value` (for example `time.dt=0.1` or `boundary.x=periodic`).\n"
      "\n"
      "All quantities are in model units: r0 = 1 (lattice spacing), m = 1 (particle mass),\n"
      "k = 1 (bond stiffness), so time is in sqrt(m/k). A unit of \"-\" means dimensionless.\n"
      "\n"
      "This file is generated from `src/lsm/scenario/schema.cpp` by `lsm keys`; do not edit it by hand.\n";

  std::string_view current_section = "\x01";  // differs from every real section, so the first key opens one
  for (const KeyDef& key : scenario_schema()) {
    const std::string_view section = key.section();
    if (section != current_section) {
      current_section = section;
      std::string heading = "Top level";
      if (section.ends_with("[]")) {
        std::string name(section.substr(0, section.size() - 2));
        for (auto at = name.find("[]."); at != std::string::npos; at = name.find("[]."))
          name.erase(at, 2);  // [[stage.load]]
        heading = fmt::format("[[{}]]", name);
      }
      else if (!section.empty())
        heading = fmt::format("[{}]", section);
      out += fmt::format("\n## {}\n\n", heading);
      for (const SectionDoc& s : section_docs)
        if (s.section == section) out += fmt::format("{}\n\n", s.doc);
      out += "| key | type | unit | default | allowed | meaning |\n";
      out += "|---|---|---|---|---|---|\n";
    }
    const std::string def = describe_default(key);
    const bool literal = key.presence == Presence::defaulted;  // a TOML value, shown as code
    out += fmt::format("| `{}` | {} | {} | {} | {} | {} |\n", key.path, describe_type(key), key.unit,
                       literal ? fmt::format("`{}`", def) : def, describe_allowed(key), key.doc);
  }
  return out;
}

}  // namespace lsm
