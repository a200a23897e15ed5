#include "lsm/output/checkpoint.hpp"

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fcntl.h>
#include <fmt/format.h>
#include <fstream>
#include <iterator>
#include <stdexcept>
#include <type_traits>
#include <unistd.h>
#include <utility>

#include "lsm/core/error.hpp"

namespace lsm {
namespace fs = std::filesystem;
namespace {

constexpr char magic[8] = {'L', 'S', 'M', 'C', 'K', 'P', 'T', '\0'};
constexpr std::size_t header_bytes = sizeof(magic) + 4 + 8;

std::uint64_t fnv1a(std::string_view s) {
  std::uint64_t h = 14695981039346656037ull;
  for (unsigned char c : s) {
    h ^= c;
    h *= 1099511628211ull;
  }
  return h;
}

struct Truncated {};  // a read past the end of the payload
struct Corrupt { const char* what; };  // a value no saved simulation has

struct Writer {
  std::string out;
  template <class T> void pod(const T& v) {
    static_assert(std::is_trivially_copyable_v<T>);
    out.append(reinterpret_cast<const char*>(&v), sizeof(T));
  }
  // Structs with padding: the same layout, the padding bytes zeroed (they hold whatever the memory
  // held), so that two runs in the same state write the same file (an MPI run, the serial one).
  void pod(const NormalLoad& v) {
    NormalLoad z;
    std::memset(static_cast<void*>(&z), 0, sizeof z);
    z.on = v.on; z.pressure = v.pressure; z.length = v.length; z.mass = v.mass;
    z.damping = v.damping; z.speed = v.speed;
    raw(z);
  }
  void pod(const FrictionTotals& v) {
    FrictionTotals z;
    std::memset(static_cast<void*>(&z), 0, sizeof z);
    for (int k = 0; k < contact_state_count; ++k) z.counts[k] = v.counts[k];
    z.solves = v.solves; z.unconverged = v.unconverged; z.sweeps = v.sweeps; z.sweeps_max = v.sweeps_max;
    z.unconverged_residual = v.unconverged_residual;
    raw(z);
  }
  void pod(const DemParams& v) {
    DemParams z;
    std::memset(static_cast<void*>(&z), 0, sizeof z);
    z.on = v.on; z.kn = v.kn; z.ks = v.ks; z.mu = v.mu; z.bending = v.bending;
    z.tensile = v.tensile; z.shear = v.shear;
    raw(z);
  }
  template <class T> void raw(const T& v) { out.append(reinterpret_cast<const char*>(&v), sizeof(T)); }
  void flag(bool b) { pod(static_cast<std::uint8_t>(b ? 1 : 0)); }
  void str(std::string_view s) {
    pod(static_cast<std::uint64_t>(s.size()));
    out.append(s);
  }
  template <class T> void vec(const std::vector<T>& v) {
    static_assert(std::is_trivially_copyable_v<T>);
    pod(static_cast<std::uint64_t>(v.size()));
    out.append(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(T));
  }
};

struct Reader {
  std::string_view in;
  std::size_t pos = 0;
  void need(std::uint64_t n) {
    if (n > in.size() - pos) throw Truncated{};
  }
  template <class T> void pod(T& v) {
    need(sizeof(T));
    std::memcpy(&v, in.data() + pos, sizeof(T));
    pos += sizeof(T);
  }
  template <class T> T get() { T v; pod(v); return v; }
  void flag(bool& b) { b = get<std::uint8_t>() != 0; }
  void str(std::string& s) {
    const auto n = get<std::uint64_t>();
    need(n);
    s.assign(in.data() + pos, n);
    pos += n;
  }
  template <class T> void vec(std::vector<T>& v) {
    const auto n = get<std::uint64_t>();
    if (n > (in.size() - pos) / sizeof(T)) throw Truncated{};
    v.resize(n);
    if (n > 0) std::memcpy(v.data(), in.data() + pos, n * sizeof(T));
    pos += n * sizeof(T);
  }
};

}  // namespace

// Every member, in one place for save and load: IO is Writer (const objects) or Reader.
struct CheckpointAccess {
  template <class IO, class P> static void particles(IO& io, P& p) {
    io.vec(p.x); io.vec(p.y); io.vec(p.vx); io.vec(p.vy); io.vec(p.fx); io.vec(p.fy);
    io.vec(p.mass); io.vec(p.radius); io.vec(p.damping);
    io.vec(p.gid); io.vec(p.grain); io.vec(p.tags); io.vec(p.motion_group);
    io.vec(p.broken_bonds); io.vec(p.heat);
    io.vec(p.omega); io.vec(p.theta); io.vec(p.torque); io.vec(p.inertia);
    io.pod(p.n_owned); io.pod(p.n_ghost);
  }

  template <class IO, class M> static void model(IO& io, M& m) {
    particles(io, m.particles);
    io.pod(m.box.lo); io.pod(m.box.length); io.pod(m.box.periodic);
    io.vec(m.bonds.i); io.vec(m.bonds.j); io.vec(m.bonds.image_x); io.vec(m.bonds.image_y);
    io.vec(m.bonds.r0); io.vec(m.bonds.k_class); io.vec(m.bonds.stiffness); io.vec(m.bonds.r_cut);
    io.pod(m.contact_k); io.pod(m.mu_s); io.pod(m.mu_d); io.pod(m.gravity);
    io.pod(m.cell_strain_rate); io.pod(m.cell_length0); io.pod(m.typical_spacing);
    io.pod(m.initial_bonds);
    io.str(m.specimen.source); io.pod(m.specimen.solid_fraction); io.pod(m.specimen.coordination);
    io.pod(m.specimen.max_overlap); io.pod(m.specimen.relax_iterations);  // (its seconds: scalars)
    io.pod(m.dem.params);
    auto& d = m.dem.bonds;
    io.vec(d.ex0); io.vec(d.ey0); io.vec(d.arm_i); io.vec(d.arm_j); io.vec(d.width);
    io.vec(d.theta_i0); io.vec(d.theta_j0); io.vec(d.tensile); io.vec(d.shear);
  }

  template <class IO, class G> static void plate(IO& io, G& g) {
    io.str(g.name); io.pod(g.drive); io.pod(g.normal); io.pod(g.load); io.vec(g.members);
    io.pod(g.member_mass); io.pod(g.imposed); io.pod(g.force); io.pod(g.displacement);
  }
  template <class IO, class W> static void wall(IO& io, W& w) {
    io.str(w.name); io.pod(w.point); io.pod(w.normal); io.pod(w.velocity);
    io.pod(w.k); io.pod(w.mu_s); io.pod(w.mu_d); io.pod(w.load); io.pod(w.offset); io.pod(w.displacement);
  }

  template <class IO, class N> static void neighbours(IO& io, N& n) {
    io.pod(n.skin_); io.pod(n.cutoff_); io.pod(n.bound_); io.pod(n.builds_);
    auto& pl = n.pairs_;
    io.vec(pl.i); io.vec(pl.j); io.vec(pl.image_x); io.vec(pl.image_y); io.vec(pl.r0);
    io.vec(pl.prior); io.vec(pl.friction);
    io.vec(n.x_ref_); io.vec(n.y_ref_); io.pod(n.ref_x0_); io.pod(n.ref_y0_); io.pod(n.ref_error_);
  }
  template <class IO, class C> static void wall_candidates(IO& io, C& c) {
    io.vec(c.particle); io.vec(c.prior); io.vec(c.friction); io.pod(c.force);
  }

  template <class IO, class C> static void contacts(IO& io, C& c) {
    io.vec(c.i); io.vec(c.j); io.vec(c.tx); io.vec(c.ty); io.vec(c.normal); io.vec(c.kind);
    io.vec(c.kinds); io.vec(c.prior); io.vec(c.u_start); io.vec(c.force);
    io.vec(c.state); io.vec(c.next_prior); io.vec(c.heat); io.vec(c.u_end);
    // What the last solve handed on to the next (FrictionCarry): a resumed run goes on as the
    // uninterrupted one does, from the same warm start.
    io.pod(c.carry_kept); io.pod(c.carry_release);
    if (c.carry_kept) io.vec(c.scratch_carry);  // (not the marks: the working copies are remade)
    if constexpr (!std::is_const_v<C>) {
      const bool kept = c.carry_kept;
      c.drop_lines();  // rebuilt from the contacts read back
      c.carry_kept = kept;
    }
  }

  template <class IO, class S> static void scalars(IO& io, S& s) {
    io.pod(s.accounts_); io.pod(s.dt_); io.pod(s.time_);
    io.vec(s.contact_wall_); io.vec(s.contact_slot_);
    // The wall clocks together, at a fixed place from the file's end (the phase times and the
    // time the specimen took to make), so that two runs' files differ there alone.
    io.pod(s.friction_totals_); io.pod(s.times_); io.pod(s.model_.specimen.seconds);
    io.pod(s.changed_fraction_); io.pod(s.changed_); io.pod(s.contact_kicks_);
    io.pod(s.wall_speed_); io.pod(s.wall_travel_); io.pod(s.dt_min_used_); io.pod(s.dt_max_used_);
    io.pod(s.time_carry_); io.pod(s.step_); io.pod(s.broken_total_); io.pod(s.potential_);
    io.pod(s.recent_sweeps_);  // (under ranks it picks the next plan's mode: the same after a resume)
  }

  template <class IO, class B> static void balance(IO& io, B& b) {
    io.pod(b.e0_); io.pod(b.e0_raw_); io.pod(b.scale_); io.pod(b.max_corrected_);
    io.pod(b.max_raw_); io.pod(b.last_);
  }

  template <class IO, class P> static void step_params(IO& io, P& p) {
    io.pod(p.dt); io.pod(p.skin); io.pod(p.alpha); io.pod(p.dt_min); io.pod(p.refine_fraction);
    io.pod(p.friction.tolerance); io.pod(p.friction.max_sweeps); io.pod(p.friction.polish_max);
    io.pod(p.friction.relaxation); io.pod(p.friction.relax_after);
    io.pod(p.sort); io.pod(p.sort_order); io.pod(p.sort_grid);  // (a resumed run renumbers as the uninterrupted one does)
  }

  static void save(Writer& w, const Simulation& s) {
    step_params(w, s.params_);
    w.flag(s.params_.adaptive);
    const Model& m = s.model_;
    model(w, m);
    pairs(w, m.particles.index_of.pairs());
    pairs(w, m.broken.entries());
    w.pod(static_cast<std::uint64_t>(m.plates.size()));
    for (const auto& g : m.plates) plate(w, g);
    w.pod(static_cast<std::uint64_t>(m.walls.size()));
    for (const auto& x : m.walls) wall(w, x);
    neighbours(w, s.neighbours_);
    w.pod(static_cast<std::uint64_t>(s.neighbours_.walls_.size()));
    for (const auto& c : s.neighbours_.walls_) wall_candidates(w, c);
    contacts(w, s.contacts_);
    scalars(w, s);
    w.flag(s.friction_on_); w.flag(s.potential_fresh_); w.flag(s.damped_);
    w.pod(s.max_speed2_);
  }

  static Simulation load(Reader& r) {
    StepParams params;
    step_params(r, params);
    r.flag(params.adaptive);
    Simulation s(Simulation::Blank{}, params);
    Model& m = s.model_;
    model(r, m);
    std::vector<std::pair<GlobalId, Index>> index;
    pairs(r, index);
    for (const auto& [id, i] : index)
      if (id < 0 || id >= (GlobalId{1} << 31) || i < 0) throw Corrupt{"a particle id or index out of range"};
    m.particles.index_of.assign(index);
    std::vector<std::pair<std::uint64_t, double>> broken;
    pairs(r, broken);
    m.broken.assign(std::move(broken));
    const BondList& b = m.bonds;
    if (b.j.size() != b.i.size() || b.image_x.size() != b.i.size() || b.image_y.size() != b.i.size() ||
        b.r0.size() != b.i.size() || b.k_class.size() != b.i.size() ||
        b.r_cut.size() != b.i.size())
      throw Corrupt{"bond arrays of different lengths"};
    for (const std::uint16_t c : m.bonds.k_class)
      if (c >= m.bonds.stiffness.size()) throw Corrupt{"a bond's stiffness class out of range"};
    m.bonds.recount_dead();  // bonds broken since the last compaction are saved as they are
    m.plates.resize(count(r, 1 << 20));
    for (auto& g : m.plates) plate(r, g);
    m.walls.resize(count(r, 1 << 20));
    for (auto& x : m.walls) wall(r, x);
    neighbours(r, s.neighbours_);
    s.neighbours_.walls_.resize(count(r, 1 << 20));
    for (auto& c : s.neighbours_.walls_) wall_candidates(r, c);
    contacts(r, s.contacts_);
    scalars(r, s);
    // (a pair list read in place is a new list: the next contact build makes its contacts anew)
    s.neighbours_.pairs_.stamp = new_stamp();
    s.built_.valid = false;
    r.flag(s.friction_on_); r.flag(s.potential_fresh_); r.flag(s.damped_);
    r.pod(s.max_speed2_);
    check_indices(s);
    return s;
  }

  // Every index the state holds points into the particle arrays, which have one length (a
  // checkpoint whose checksum was forged after an edit would otherwise crash the run).
  static void check_indices(const Simulation& s) {
    const ParticleStore& p = s.model_.particles;
    const std::size_t n = p.x.size();
    for (std::size_t len : {p.size(), p.y.size(), p.vx.size(), p.vy.size(), p.fx.size(), p.fy.size(), p.mass.size(),
                            p.radius.size(), p.damping.size(), p.gid.size(), p.grain.size(),
                            p.tags.size(), p.motion_group.size(), p.broken_bonds.size(), p.heat.size()})
      if (len != n) throw Corrupt{"particle arrays of different lengths"};
    for (std::size_t len : {p.omega.size(), p.theta.size(), p.torque.size(), p.inertia.size()})
      if (len != 0 && len != n) throw Corrupt{"particle arrays of different lengths"};
    auto particle = [n](Index k) { return k >= 0 && static_cast<std::size_t>(k) < n; };
    auto all = [&](const std::vector<Index>& v, bool wall_side, const char* what) {
      for (const Index k : v)
        if (!particle(k) && !(wall_side && k == no_particle)) throw Corrupt{what};
    };
    for (const auto& [id, k] : p.index_of.pairs())
      if (!particle(k)) throw Corrupt{"a particle id or index out of range"};
    all(s.model_.bonds.i, false, "a bond's particle out of range");
    all(s.model_.bonds.j, false, "a bond's particle out of range");
    for (const Plate& g : s.model_.plates) all(g.members, false, "a plate member out of range");
    const PairList& pl = s.neighbours_.pairs_;
    for (std::size_t len : {pl.j.size(), pl.image_x.size(), pl.image_y.size(), pl.r0.size(), pl.prior.size(),
                            pl.friction.size()})
      if (len != pl.i.size()) throw Corrupt{"pair arrays of different lengths"};
    all(pl.i, false, "a pair's particle out of range");
    all(pl.j, false, "a pair's particle out of range");
    if (s.neighbours_.x_ref_.size() != n || s.neighbours_.y_ref_.size() != n)
      throw Corrupt{"the neighbour list's reference positions"};
    if (s.neighbours_.walls_.size() != s.model_.walls.size()) throw Corrupt{"wall candidates of a wall that is not there"};
    for (const WallCandidates& w : s.neighbours_.walls_) {
      if (w.prior.size() != w.particle.size() || w.friction.size() != w.particle.size())
        throw Corrupt{"wall candidate arrays of different lengths"};
      all(w.particle, false, "a wall candidate out of range");
    }
    const FrictionContacts& fc = s.contacts_;
    const std::size_t nc = fc.i.size();
    for (std::size_t len : {fc.j.size(), fc.tx.size(), fc.ty.size(), fc.normal.size(), fc.kind.size(),
                            fc.prior.size(), fc.u_start.size(), fc.force.size(), fc.next_prior.size()})
      if (len != nc) throw Corrupt{"contact arrays of different lengths"};
    for (const std::uint16_t k : fc.kind)
      if (k >= fc.kinds.size()) throw Corrupt{"a contact's friction law out of range"};
    for (std::size_t len : {fc.state.size(), fc.heat.size(), fc.u_end.size()})  // (outputs: empty before a solve)
      if (len != 0 && len != nc) throw Corrupt{"contact arrays of different lengths"};
    if (fc.carry_kept && fc.scratch_carry.size() < n) throw Corrupt{"the carried warm start"};
    all(fc.i, true, "a contact's particle out of range");
    all(fc.j, false, "a contact's particle out of range");
    for (const std::int16_t g : p.motion_group)
      if (g != free_motion && (g < 0 || static_cast<std::size_t>(g) >= s.model_.plates.size()))
        throw Corrupt{"a particle's plate out of range"};
  }

  static void save(Writer& w, const EnergyBalance& b) {
    w.flag(b.started_);
    balance(w, b);
  }
  static void load(Reader& r, EnergyBalance& b) {
    r.flag(b.started_);
    balance(r, b);
  }

 private:
  // A map's entries, sorted by key, as two arrays.
  template <class A, class B> static void pairs(Writer& w, const std::vector<std::pair<A, B>>& v) {
    std::vector<A> a;
    std::vector<B> b;
    for (const auto& [x, y] : v) { a.push_back(x); b.push_back(y); }
    w.vec(a);
    w.vec(b);
  }
  template <class A, class B> static void pairs(Reader& r, std::vector<std::pair<A, B>>& v) {
    std::vector<A> a;
    std::vector<B> b;
    r.vec(a);
    r.vec(b);
    if (a.size() != b.size()) throw Truncated{};
    v.clear();
    for (std::size_t k = 0; k < a.size(); ++k) v.emplace_back(a[k], b[k]);
  }

 public:
  static std::size_t count(Reader& r, std::uint64_t limit) {
    const auto n = r.get<std::uint64_t>();
    if (n > limit) throw Truncated{};
    return static_cast<std::size_t>(n);
  }
};

std::uint64_t file_mark(const fs::path& file, std::uint64_t bytes) {
  constexpr std::uint64_t span = 4096;
  std::ifstream in(file, std::ios::binary);
  if (!in) return 0;
  const std::uint64_t from = bytes > span ? bytes - span : 0;
  std::string tail(bytes - from, '\0');
  in.seekg(static_cast<std::streamoff>(from));
  if (!in.read(tail.data(), static_cast<std::streamsize>(tail.size()))) return 0;
  return fnv1a(tail);
}

std::string encode_checkpoint(std::string_view scenario_toml, const Simulation& sim,
                              const RunProgress& progress) {
  if (sim.mid_step()) throw std::logic_error("checkpoint of a step that began the next one (Simulation::mid_step)");
  if (!sim.pair_memory_whole())
    throw std::logic_error("checkpoint with the pairs' friction memory in the contacts (Simulation::complete_pair_memory first)");
  Writer w;
  w.str(scenario_toml);
  CheckpointAccess::save(w, progress.balance);
  w.pod(progress.reported);
  w.pod(progress.energy_csv_bytes);
  w.pod(progress.contacts_csv_bytes);
  w.pod(progress.target_step);
  w.pod(progress.stage);
  w.pod(progress.stage_step);
  w.pod(progress.stage_origin);
  w.pod(static_cast<std::uint64_t>(progress.files.size()));
  for (const auto& [name, size] : progress.files) {
    w.str(name);
    w.pod(size);
  }
  w.vec(progress.marks);
  w.vec(progress.experiment);
  CheckpointAccess::save(w, sim);
  std::string file(magic, sizeof(magic));
  const std::uint32_t version = checkpoint_format_version;
  const auto size = static_cast<std::uint64_t>(w.out.size());
  const std::uint64_t sum = fnv1a(w.out);
  file.append(reinterpret_cast<const char*>(&version), sizeof(version));
  file.append(reinterpret_cast<const char*>(&size), sizeof(size));
  file += w.out;
  file.append(reinterpret_cast<const char*>(&sum), sizeof(sum));
  return file;
}

Checkpoint decode_checkpoint(std::string_view bytes, const std::string& source) {
  auto fail = [&](const std::string& why) {
    return InputError(fmt::format("checkpoint '{}' {}; it cannot be resumed", source, why));
  };
  if (bytes.size() < sizeof(magic) || std::memcmp(bytes.data(), magic, sizeof(magic)) != 0)
    throw fail(bytes.size() < sizeof(magic) ? "is truncated (shorter than its header)"
                                            : "is not an lsm checkpoint (bad magic)");
  if (bytes.size() < header_bytes) throw fail("is truncated (shorter than its header)");
  std::uint32_t version = 0;
  std::uint64_t size = 0;
  std::memcpy(&version, bytes.data() + sizeof(magic), sizeof(version));
  std::memcpy(&size, bytes.data() + sizeof(magic) + 4, sizeof(size));
  if (version != checkpoint_format_version)
    throw fail(fmt::format("has format version {}, this lsm reads version {}", version,
                           checkpoint_format_version));
  const std::uint64_t whole = header_bytes + size + 8;
  if (size > bytes.size() || bytes.size() != whole)
    throw fail(fmt::format("is truncated or damaged ({} bytes; its header gives {})",
                           bytes.size(), whole));
  const std::string_view payload = bytes.substr(header_bytes, size);
  std::uint64_t sum = 0;
  std::memcpy(&sum, bytes.data() + header_bytes + size, sizeof(sum));
  if (sum != fnv1a(payload)) throw fail("is corrupt (checksum mismatch)");
  Reader r{payload};
  Checkpoint c;
  try {
    r.str(c.scenario_toml);
    CheckpointAccess::load(r, c.progress.balance);
    r.pod(c.progress.reported);
    r.pod(c.progress.energy_csv_bytes);
    r.pod(c.progress.contacts_csv_bytes);
    r.pod(c.progress.target_step);
    r.pod(c.progress.stage);
    r.pod(c.progress.stage_step);
    r.pod(c.progress.stage_origin);
    c.progress.files.resize(CheckpointAccess::count(r, 1 << 10));
    for (auto& [name, size] : c.progress.files) {
      r.str(name);
      r.pod(size);
    }
    r.vec(c.progress.marks);
    r.vec(c.progress.experiment);
    c.sim.emplace(CheckpointAccess::load(r));
  } catch (const Truncated&) {
    throw fail("is corrupt (a section runs past the end of the payload)");
  } catch (const Corrupt& c) {
    throw fail(fmt::format("is corrupt ({})", c.what));
  }
  if (r.pos != payload.size()) throw fail("is corrupt (bytes left after the last section)");
  return c;
}

void write_checkpoint(const fs::path& file, std::string_view scenario_toml, const Simulation& sim,
                      const RunProgress& progress) {
  const std::string bytes = encode_checkpoint(scenario_toml, sim, progress);
  const fs::path tmp = file.string() + ".tmp";
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0)
    throw InputError(fmt::format("cannot write '{}': {}", tmp.string(), std::strerror(errno)));
  std::size_t done = 0;
  while (done < bytes.size()) {
    const ssize_t n = ::write(fd, bytes.data() + done, bytes.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      const int err = errno;
      ::close(fd);
      throw InputError(fmt::format("cannot write '{}': {}", tmp.string(), std::strerror(err)));
    }
    done += static_cast<std::size_t>(n);
  }
  if (::fsync(fd) != 0 || ::close(fd) != 0)
    throw InputError(fmt::format("cannot write '{}': {}", tmp.string(), std::strerror(errno)));
  fs::rename(tmp, file);
  // The rename itself reaches the disk with the folder.
  const fs::path dir = file.has_parent_path() ? file.parent_path() : fs::path(".");
  const int dfd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (dfd >= 0) {
    ::fsync(dfd);
    ::close(dfd);
  }
}

Checkpoint read_checkpoint(const fs::path& file) {
  std::error_code ec;
  if (fs::is_directory(file, ec)) throw InputError(fmt::format("checkpoint '{}' is a folder, not a file", file.string()));
  std::ifstream in(file, std::ios::binary);
  if (!in)
    throw InputError(fmt::format("checkpoint '{}' not found: {}", file.string(),
                                 std::strerror(errno)));
  const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  return decode_checkpoint(bytes, file.string());
}

}  // namespace lsm
