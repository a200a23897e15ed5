#pragma once
// The friction solve of one kick (MODEL.md section 3): kick-average Coulomb forces of all touching
// unbonded contacts, coupled through the particles they share, with the stick / slip / start /
// stop / bounce rules and the heat each makes. It knows nothing of how contacts are found.
#include <cstdint>
#include <memory>
#include <vector>

#include "lsm/core/particles.hpp"
#include "lsm/friction/contact_lines.hpp"
#include "lsm/friction/contact_schedule.hpp"

namespace lsm {

enum class ContactState : std::uint8_t { stick = 0, slip, start, stop, bounce };
inline constexpr int contact_state_count = 5;
inline constexpr const char* contact_state_names[contact_state_count] = {"stick", "slip", "start",
                                                                         "stop", "bounce"};
inline constexpr Index no_particle = -1;  // the "i" side of a contact with an imposed body (wall)

class FrictionShare;   // the ranks sharing a solve under MPI (friction_share.hpp)
struct PolishPattern;  // the exact solve's matrix pattern and symbolic analysis (friction_solve.cpp)

// The solve's working copy of a contact: what a sweep reads, in 40 bytes (a structure of arrays
// costs a line per field when the line solves visit contacts out of order). W_kk is not kept: a
// visit sums it from the bodies it loads and divides (the mobilities are fixed through the kick,
// so the division is off the chain of velocity updates that consecutive contacts share): the
// same bits and time as with W_kk and 1 / W_kk kept (bench_friction 256 x 256, 13.1-13.4 ms a
// step), 48 bytes a particle less at 6 contacts a particle. What only a
// contact slipping before the kick reads (mu_d N, u_start) is kept beside it (scratch_dyn,
// u_start), and so is what only a wall's contact reads (other_u: without it the passes that
// stream the working copies read an eighth less; bench_friction 256 x 256 13.3 -> 13.0 ms a step).
struct ContactHot {
  std::int32_t a, b;  // i (no_particle for a wall) and j
  double tx, ty;
  double hold;        // bound of the holding force: mu_s N, or mu_d N once the contact gave way
  std::int8_t prior;
};
static_assert(sizeof(ContactHot) == 40);
// A particle's velocity and mobility during the solve, in half a cache line.
struct alignas(32) BodyHot {
  double vx, vy, mob;
  double moved;  // the sizes of its velocity changes in this solve, added up (Solver::sweeps)
};

// What a contact's law reads besides its geometry, alike for many contacts (the pairs', each
// wall's): the coefficients and other_u, the tangential velocity of a wall on the i side.
struct FrictionKind {
  double mu_s, mu_d, other_u;
};

// Contacts of one kick as structure of arrays. Friction f acts on j along the tangent t and -f t on
// i. The tangential relative velocity is u = (v_j - v_i) . t - other_u, where other_u is the
// tangential velocity of a wall on the i side (i = no_particle), and 0 for particle pairs.
struct FrictionContacts {
  std::vector<Index> i, j;
  std::vector<double> tx, ty;
  std::vector<double> normal;          // N >= 0, fixed during the kick
  // Per contact its entry of `kinds` (2 bytes where mu_s, mu_d and other_u took 24: a tenth of a
  // frictional packing's memory); a handful of kinds, found by exact value (kind_of).
  std::vector<std::uint16_t> kind;
  std::vector<FrictionKind> kinds;
  double mu_s(std::size_t k) const { return kinds[kind[k]].mu_s; }
  double mu_d(std::size_t k) const { return kinds[kind[k]].mu_d; }
  double other_u(std::size_t k) const { return kinds[kind[k]].other_u; }
  std::uint16_t kind_of(double ms, double md, double ou);  // the entry of these values, made if new
  std::vector<std::int8_t> prior;      // before the kick: 0 stuck, +1 / -1 slipping along +t / -t
  std::vector<double> u_start;         // u at the start of the kick (for the stop instant tau)
  std::vector<double> force;           // in: warm start; out: kick-average friction
  std::vector<ContactState> state;     // out
  std::vector<std::int8_t> next_prior; // out: the prior of the next kick
  std::vector<double> heat;            // out: frictional heat made in this kick, >= 0
  std::vector<double> u_end;           // out

  // Solver scratch, kept so that a solve allocates nothing once sizes settle.
  std::vector<ContactHot> scratch_hot;
  std::vector<double> scratch_dyn;  // mu_d N
  std::vector<double> scratch_seen; // per contact: its particles' BodyHot::moved at its last visit
  std::vector<BodyHot> scratch_body;
  // Lines of contacts for the line solves, built by the first line pass on this set of contacts
  // and kept for later solves on it (the two kicks that share a set of positions): a pure function
  // of i, j, tx, ty, so a run resumed from a checkpoint gives the same figures. clear, resize and
  // add drop them; code that rewrites i, j, tx or ty in place must call drop_lines().
  ContactLines lines;
  bool lines_built = false;
  void drop_lines() { lines_built = schedule_built = carry_kept = hot_current = false; }
  // The geometry (tx, ty, normal) rewritten in place, the ends kept: the schedule stays.
  void new_geometry() { lines_built = carry_kept = hot_current = false; }
  // The sweeps' order (ContactSchedule), made by the first solve on this set of contacts (a
  // function of i and j alone) and dropped with the lines.
  ContactSchedule schedule;
  bool schedule_built = false;
  std::vector<std::uint8_t> scratch_dirty;         // per line: a contact moved by > tolerance
  std::vector<std::uint8_t> scratch_flags;         // per sum block of contacts
  std::vector<std::int32_t> scratch_segment;  // these four: the longest line's room a thread
  std::vector<double> scratch_couple, scratch_c, scratch_d;
  // Per particle, what a solve with FrictionCarry::keep leaves for the next solve on these
  // contacts: the velocity its friction forces made (end minus free velocity), its mobility and
  // end velocity; per contact, whether its working copy needs more than its prior (scratch_mark).
  struct Carry {
    double dvx, dvy, mob, ex, ey;
  };
  std::vector<Carry> scratch_carry;
  std::vector<std::uint8_t> scratch_mark, scratch_mark_last;
  bool carry_kept = false;     // scratch_carry is that of the last solve, on these contacts
  bool carry_release = false;  // some contact of theirs has mu_s > mu_d
  bool hot_current = false;    // scratch_hot and scratch_dyn are the last solve's (not checkpointed)
  // The exact solve's pattern of W and its analysis, kept while i and j stay the same (it checks
  // them; not checkpointed: a function of them). Copies share it: solve them one after another,
  // not at once on threads.
  std::shared_ptr<PolishPattern> polish_pattern;

  std::size_t size() const { return i.size(); }
  void clear();
  void resize(std::size_t n);  // every array to n contacts (no allocation below the capacity)
  void add(Index pi, Index pj, double t_x, double t_y, double n, double ms, double md, double ou,
           std::int8_t pr, double us, double warm);
};

struct FrictionParams {
  double tolerance = 1e-11;       // on end velocities, r0/sqrt(m/k)
  int max_sweeps = 2000;          // Gauss-Seidel sweeps per pass
  bool line_solves = true;        // exact solves of held chains (ContactLines) between sweeps
  std::size_t polish_max = 65536; // exact solve (active-set Newton) between sweep batches when at
                                  // most this many contacts are off their bounds (0: never)
  int polish_after = 200;         // sweeps of a pass before the exact solve is tried after every
                                  // batch; before, only after a batch that stalled far from the
                                  // tolerance (Solver; 0: after every batch)
  double relaxation = 1.5;        // over-relaxation omega of the sweeps after relax_after of a
  int relax_after = 8;            // pass (1: plain Gauss-Seidel); in [1, 2)
  std::size_t replicate_at_most = 32768;  // under MPI, a solve of at most this many contacts runs
                                         // whole on every rank (FrictionShare::plan)
};

struct FrictionStats {
  int sweeps = 0;                 // Gauss-Seidel sweeps, all passes
  int passes = 0;                 // re-solves after contacts started or bounced
  bool converged = true;
  bool carried = false;           // the first pass reused the last solve's warm start (FrictionCarry)
  double residual = 0;            // largest velocity change of the last sweep, or the largest
                                  // local-rule residual after an exact solve that finished it or
                                  // at the end of a solve that did not converge
  std::int64_t counts[contact_state_count] = {0, 0, 0, 0, 0};
  // Wall time in each part of the solve: the first pass (copies in, start velocities, warm
  // start), sweeps, line passes (with the line build), exact solves, classification (and copy out).
  double seconds_start = 0, seconds_sweeps = 0, seconds_lines = 0, seconds_polish = 0,
         seconds_classify = 0;
  double seconds_line_build = 0;  // the part of seconds_lines that built the lines
};

// vx, vy: end-of-kick velocities without friction on entry, with it on return. mobility[p] is
// the velocity change per unit kick-average force (h/m, less with viscosity; 0 for imposed motion).
// With start_vx, start_vy (the velocities at the start of the kick) u_start and prior are set
// here, in the warm-start pass, from them and the contact's memory next_prior (a contact that
// has just closed, stuck with no force, slips in the direction it arrives with); without them
// they are given. particles: the length of vx, vy and mobility (0: one past the largest index of
// the contacts).
FrictionStats friction_solve(FrictionContacts& c, double* vx, double* vy, const double* mobility,
                             double h, const FrictionParams& params,
                             const double* start_vx = nullptr, const double* start_vy = nullptr,
                             std::size_t particles = 0);

// A solve's hand-over to the next solve on the same contacts (the kick at the end of a step and
// the one starting the next share positions, contacts and, with the same step, mobilities).
struct FrictionCarry {
  bool keep = false;   // keep what the next solve needs to reuse this one's warm start
  // Start from the last solve's forces without applying them contact by contact: each particle
  // gets the velocity they made in the last solve (its friction forces are the same, as are its
  // mobility and the contacts' tangents), and the contacts' working copies are kept. Taken when
  // the last solve kept its carry on these contacts and every particle's mobility is the same
  // (else the full first pass runs). It gives the full pass's solve up to round-off, not its
  // bits: checkpoints hold the carry, so that a resumed run takes the same path.
  bool reuse = false;
};

// The same solve on velocities the caller has put in c.scratch_body (one BodyHot per particle:
// the end-of-kick velocity without friction, the mobility, moved = 0; at least `particles` of
// them), where it leaves the end velocities: a caller that makes the free velocities and reads the
// end ones in loops of its own saves the two copies (Simulation's frictional kick).
FrictionStats friction_solve_bodies(FrictionContacts& c, double h, const FrictionParams& params,
                                    const double* start_vx, const double* start_vy,
                                    std::size_t particles, FrictionCarry carry = {},
                                    FrictionShare* share = nullptr);

}  // namespace lsm
