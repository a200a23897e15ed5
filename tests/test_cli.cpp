// The command line, run for real: exit codes, one-line errors, no summary.json after a failure,
// the output files of a good run, help and `lsm keys`.
#include <gtest/gtest.h>
#include <fmt/format.h>

#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>
#include <string>
#include <vector>

#include "process_support.hpp"

namespace {

namespace fs = std::filesystem;

constexpr int exit_ok = 0, exit_bad_input = 2, exit_unstable = 3;

using lsm::test::quote;
using lsm::test::read_text;
using lsm::test::Result;
using lsm::test::write_text;

class Cli : public lsm::test::TempDirTest {
 protected:
  fs::path scenario(const std::string& name, const std::string& text) const {
    const fs::path p = dir() / (name + ".toml");
    write_text(p, text);
    return p;
  }

  // Runs `lsm <args>` with the test folder as working directory.
  Result lsm(const std::string& args) const { return ::lsm::test::run_lsm(dir(), args); }

  // `lsm run <scenario text> --out <dir>/out <extra>`; the output folder is dir()/"out".
  Result run(const std::string& text, const std::string& extra = "") const {
    const fs::path s = scenario("s", text);
    return lsm("run " + quote(s.string()) + " --out " + quote(out_dir().string()) + " " + extra);
  }
  fs::path out_dir() const { return dir() / "out"; }
};

// A bad input: the exit code, exactly one stderr line "lsm: error: ..." containing every needle,
// nothing on the way to a summary.
void expect_error(const Result& r, int code, const std::vector<std::string>& needles) {
  EXPECT_EQ(r.code, code) << "stderr: " << r.err;
  ASSERT_FALSE(r.err.empty());
  EXPECT_EQ(r.err.back(), '\n') << r.err;
  EXPECT_EQ(r.err.find('\n'), r.err.size() - 1) << "stderr must be one line:\n" << r.err;
  if (code == exit_bad_input) {
    EXPECT_EQ(r.err.rfind("lsm: error: ", 0), 0u) << r.err;
  }
  for (const auto& n : needles) EXPECT_NE(r.err.find(n), std::string::npos) << "no '" << n << "' in: " << r.err;
}

void expect_no_summary(const fs::path& out) {
  EXPECT_FALSE(fs::exists(out / "summary.json")) << out;
}

// A JSON object key, found by a scan (the summary is written by one formatter; no parser needed).
bool has_key(const std::string& json, const std::string& key, std::size_t from = 0) {
  const std::regex re("\"" + key + "\"\\s*:");
  std::smatch m;
  const std::string tail = json.substr(from);
  return std::regex_search(tail, m, re);
}

const std::string tiny_lattice =
    "[lattice]\nnx = 4\nny = 4\n[initial]\nvelocity_rms = 0.01\n[time]\nsteps = 20\n"
    "[output]\nenergy_interval = 5\nprogress = 0.0\n";

const std::string resting_lattice = "[lattice]\nnx = 4\nny = 4\n[time]\nsteps = 20\n[output]\nprogress = 0.0\n";

std::string last_line(const std::string& s) {
  std::string t = s;
  while (!t.empty() && t.back() == '\n') t.pop_back();
  const auto nl = t.rfind('\n');
  return nl == std::string::npos ? t : t.substr(nl + 1);
}

// ---- bad scenario keys and values -------------------------------------------------------------

TEST_F(Cli, UnknownKeyIsNamed) {
  const Result r = run("[time]\ndtt = 0.1\n");
  expect_error(r, exit_bad_input, {"time.dtt"});
  expect_no_summary(out_dir());
}

TEST_F(Cli, WrongTypeIsNamed) {
  const Result r = run("[lattice]\nnx = \"ten\"\n");
  expect_error(r, exit_bad_input, {"lattice.nx"});
  expect_no_summary(out_dir());
}

TEST_F(Cli, NegativeBondStiffnessIsRefused) {
  const Result r = run("[lattice]\n[bond]\nk = -1.0\n");
  expect_error(r, exit_bad_input, {"bond.k"});
  expect_no_summary(out_dir());
}

TEST_F(Cli, ZeroContactStiffnessIsRefused) {
  const Result r = run("[lattice]\n[contact]\nk = 0.0\n");
  expect_error(r, exit_bad_input, {"contact.k"});
  expect_no_summary(out_dir());
}

TEST_F(Cli, ZeroMassIsRefused) {
  const Result r = run("[lattice]\nmass = 0.0\n");
  expect_error(r, exit_bad_input, {"lattice.mass"});
  expect_no_summary(out_dir());
}

TEST_F(Cli, ZeroSpacingIsRefused) {
  const Result r = run("[lattice]\nspacing = 0.0\n");
  expect_error(r, exit_bad_input, {"lattice.spacing"});
  expect_no_summary(out_dir());
}

TEST_F(Cli, NegativeParticleRadiusIsRefused) {
  const Result r = run("[[particle]]\nx = 0.0\ny = 0.0\nradius = -1.0\n"
                       "[[particle]]\nx = 3.0\ny = 0.0\n");
  expect_error(r, exit_bad_input, {"particle[0].radius"});
  expect_no_summary(out_dir());
}

TEST_F(Cli, DtAboveStabilityLimitIsRefused) {
  const Result r = run("[lattice]\nnx = 4\nny = 4\n[time]\ndt = 0.9\n");
  expect_error(r, exit_bad_input, {"time.dt", "stability limit", "0.816"});
  expect_no_summary(out_dir());
  EXPECT_FALSE(fs::exists(out_dir())) << "a refused run leaves no folder it made";
  const Result deep = lsm("run " + quote(scenario("s", "[lattice]\nnx = 4\nny = 4\n[time]\ndt = 0.9\n").string()) +
                          " --out " + quote((dir() / "new" / "a" / "b").string()));
  expect_error(deep, exit_bad_input, {"stability limit"});
  EXPECT_FALSE(fs::exists(dir() / "new")) << "nor the parents it made for it";
}

TEST_F(Cli, OverlappingParticlesAreNamed) {
  const Result r = run("[[particle]]\nx = 0.0\ny = 0.0\nradius = 0.5\n"
                       "[[particle]]\nx = 0.5\ny = 0.0\nradius = 0.5\n");
  expect_error(r, exit_bad_input, {"overlap"});
  EXPECT_TRUE(std::regex_search(r.err, std::regex("\\b0\\b"))) << r.err;
  EXPECT_TRUE(std::regex_search(r.err, std::regex("\\b1\\b"))) << r.err;
  expect_no_summary(out_dir());
}

// ---- files and folders --------------------------------------------------------------------------

TEST_F(Cli, MissingScenarioFileIsNamed) {
  const fs::path missing = dir() / "no-such-scenario.toml";
  const Result r = lsm("run " + quote(missing.string()) + " --out " + quote(out_dir().string()));
  expect_error(r, exit_bad_input, {"no-such-scenario.toml"});
  expect_no_summary(out_dir());
}

TEST_F(Cli, OutputFolderUnderAFileIsRefused) {
  const fs::path file = dir() / "plain-file";
  write_text(file, "not a folder\n");
  const fs::path out = file / "sub";
  const fs::path s = scenario("s", tiny_lattice);
  const Result r = lsm("run " + quote(s.string()) + " --out " + quote(out.string()));
  expect_error(r, exit_bad_input, {out.string()});
  EXPECT_TRUE(fs::is_regular_file(file));
  EXPECT_EQ(read_text(file), "not a folder\n");
}

TEST_F(Cli, OutputFolderThatIsAFileIsRefused) {
  const fs::path file = dir() / "plain-file";
  write_text(file, "not a folder\n");
  const fs::path s = scenario("s", tiny_lattice);
  const Result r = lsm("run " + quote(s.string()) + " --out " + quote(file.string()));
  expect_error(r, exit_bad_input, {file.string()});
  EXPECT_EQ(read_text(file), "not a folder\n");
}

TEST_F(Cli, NonEmptyOutputFolderNeedsOverwrite) {
  fs::create_directories(out_dir());
  write_text(out_dir() / "keep.txt", "old\n");
  const Result refused = run(tiny_lattice);
  expect_error(refused, exit_bad_input, {out_dir().string(), "--overwrite"});
  expect_no_summary(out_dir());
  EXPECT_FALSE(fs::exists(out_dir() / "energy.csv"));
  EXPECT_EQ(read_text(out_dir() / "keep.txt"), "old\n");

  // An earlier run's outputs that this run does not write go (none may pass for this run's);
  // the folder's other files and folders stay.
  write_text(out_dir() / "series.csv", "step,strain\n1,2\n");
  fs::create_directories(out_dir() / "snapshots");
  write_text(out_dir() / "snapshots" / "particles_000000100.vtu", "<VTKFile/>\n");
  write_text(out_dir() / "particles.pvd", "<VTKFile/>\n");
  fs::create_directories(out_dir() / "bare_fault" / "snapshots");
  write_text(out_dir() / "bare_fault" / "energy.csv", "step\n");
  write_text(out_dir() / "bare_fault" / "snapshots" / "particles_000000000.vtu", "<VTKFile/>\n");
  fs::create_directories(out_dir() / "notes");
  write_text(out_dir() / "notes" / "a.txt", "mine\n");
  fs::create_directories(out_dir() / "figures");
  write_text(out_dir() / "figures" / "energy.png", "png\n");
  write_text(out_dir() / "figures" / "paper.pdf", "mine\n");
  fs::create_directories(out_dir() / "lsm");
  write_text(out_dir() / "lsm" / "summary.json", "{}\n");
  write_text(out_dir() / "lsm" / "my_notes.txt", "mine\n");
  // A folder where every run writes a file: refused before anything is removed.
  fs::create_directories(out_dir() / "contacts.csv");
  const Result refused_dir = run(tiny_lattice, "--overwrite");
  expect_error(refused_dir, exit_bad_input, {"holds a folder 'contacts.csv'"});
  EXPECT_TRUE(fs::exists(out_dir() / "series.csv"));
  EXPECT_TRUE(fs::exists(out_dir() / "snapshots" / "particles_000000100.vtu"));
  fs::remove(out_dir() / "contacts.csv");
  const Result ok = run(tiny_lattice, "--overwrite");
  EXPECT_EQ(ok.code, exit_ok) << ok.err;
  EXPECT_TRUE(fs::exists(out_dir() / "summary.json"));
  EXPECT_TRUE(fs::exists(out_dir() / "energy.csv"));
  for (const char* gone : {"series.csv", "snapshots", "particles.pvd", "bare_fault", "figures/energy.png", "lsm/summary.json"})
    EXPECT_FALSE(fs::exists(out_dir() / gone)) << gone;
  EXPECT_EQ(read_text(out_dir() / "keep.txt"), "old\n");
  EXPECT_EQ(read_text(out_dir() / "notes" / "a.txt"), "mine\n");
  EXPECT_EQ(read_text(out_dir() / "figures" / "paper.pdf"), "mine\n");
  EXPECT_EQ(read_text(out_dir() / "lsm" / "my_notes.txt"), "mine\n");
}

// ---- an unstable run ----------------------------------------------------------------------------

// Far apart at the start, but the stiff contact they will make blows up at this step: refused
// before the run (it used to pass the static check and blow up at the collision), as is a wall
// too stiff for the lightest particle.
TEST_F(Cli, StiffContactToComeIsRefusedBeforeTheRun) {
  const std::string two = "[[particle]]\nx = 0.0\ny = 0.0\nradius = 0.5\nvx = 0.5\n"
                          "[[particle]]\nx = 3.0\ny = 0.0\nradius = 0.5\nvx = -0.5\nmass = 4.0\n"
                          "[time]\ndt = 0.2\nsteps = 1000\n[output]\nprogress = 0.0\n";
  // omega^2 = k (1/m_1 + 1/m_2) = 1e6 x 1.25: the limit 2 / omega = 1.789e-3
  const Result r = run(two + "[contact]\nk = 1e6\n");
  expect_error(r, exit_bad_input, {"time.dt: 0.2 is above the stability limit 0.001789", "set by particle 0",
                                   "in a contact it may make"});
  expect_no_summary(out_dir());
  // The same pair with k = 40: limit 2 / sqrt(50) = 0.283, runs.
  EXPECT_EQ(run(two + "[contact]\nk = 40.0\n", "--overwrite").code, exit_ok);
  // A wall of k = 200 for the particle of mass 1: limit 2 / sqrt(200) = 0.1414.
  const Result w = run(two + "[contact]\nk = 40.0\n[[wall]]\nname = \"floor\"\npoint = [0.0, -2.0]\n"
                       "normal = [0.0, 1.0]\nk = 200.0\n", "--overwrite");
  expect_error(w, exit_bad_input, {"time.dt: 0.2 is above the stability limit 0.1414"});
}

// A speed so large that its square overflows (finite, but past 1e154) stops the run by its first
// energy sample, naming a particle, and writes no checkpoint of that state.
TEST_F(Cli, SpeedWhoseSquareOverflowsStopsAtOnce) {
  const Result r = run(tiny_lattice, "--set initial.velocity_rms=1e160 --set output.checkpoint_interval=5");
  expect_error(r, exit_unstable, {});
  EXPECT_TRUE(std::regex_search(r.err, std::regex("^lsm: unstable at step [1-5], particle [0-9]+: "))) << r.err;
  EXPECT_FALSE(fs::exists(out_dir() / "checkpoint.lsmc"));
  expect_no_summary(out_dir());
}

// Energy that runs away between energy samples (every 100 steps here) is caught before each
// checkpoint: the checkpoint kept is the last one before the balance error passed check.runaway
// (0.5), found step by step in the same run sampled every step, not one written after it.
TEST_F(Cli, RunawayBetweenEnergySamplesKeepsTheLastGoodCheckpoint) {
  const std::string block = "name = \"b\"\n[lattice]\nnx = 16\nny = 16\n[output]\nprogress = 0.0\n";
  // (contact.k 40 passes the static check, dt 0.2 below 2 / sqrt(2 x 40): the many contacts of the
  // broken lattice then make it unstable)
  const std::string blow = "--set bond.eps_c=0.05 --set contact.k=40.0 --set initial.velocity_rms=0.05";
  const Result stepwise = lsm("run " + quote(scenario("b", block).string()) + " --out every " + blow +
                              " --set output.energy_interval=1");
  ASSERT_EQ(stepwise.code, exit_unstable) << stepwise.err;
  const auto e = ::lsm::test::read_columns(dir() / "every" / "energy.csv", {"step", "balance_error"});
  double ran_away = -1;  // the first step past check.runaway
  for (std::size_t k = 0; k < e[0].size() && ran_away < 0; ++k)
    if (e[1][k] > 0.5) ran_away = e[0][k];
  ASSERT_GT(ran_away, 10);
  const Result r = run(block, blow + " --set output.checkpoint_interval=10");
  expect_error(r, exit_unstable, {"runaway energy"});
  std::smatch at;
  ASSERT_TRUE(std::regex_search(r.err, at, std::regex("unstable at step ([0-9]+)"))) << r.err;
  const double found = std::stod(at[1].str());
  expect_no_summary(out_dir());
  ASSERT_TRUE(fs::exists(out_dir() / "checkpoint.lsmc"));
  const Result resumed = lsm("resume " + quote(out_dir().string()) + " --steps 0");
  ASSERT_EQ(resumed.code, exit_ok) << resumed.err;
  std::smatch from;
  ASSERT_TRUE(std::regex_search(resumed.err, from, std::regex("resuming .* at step ([0-9]+)"))) << resumed.err;
  const double kept = std::stod(from[1].str());
  std::printf("[ figures ] runaway past 0.5 at step %.0f (sampled every step), found at step %.0f, checkpoint "
              "kept from step %.0f\n", ran_away, found, kept);
  EXPECT_LT(kept, ran_away) << "the checkpoint kept is from before the runaway";
  EXPECT_GE(kept, ran_away - 10) << "and it is the last one before it";
  EXPECT_LE(found, ran_away + 10) << "found by the next checkpoint";
}

// The name makes the default output folder out/<name>: a path there (out/../../etc/x) is refused
// unless --out names the folder; a file named ..toml gets the name "scenario".
TEST_F(Cli, NameThatIsAPathCannotNameTheOutputFolder) {
  for (const char* bad : {"../../etc/x", "/tmp/abs", "..", ".", "a/b"}) {  // ("" is refused as empty)
    const Result r = lsm("run " + quote(scenario("named", fmt::format("name = \"{}\"\n[lattice]\nnx = 4\nny = 4\n[time]\nsteps = 2\n", bad)).string()));
    expect_error(r, exit_bad_input, {fmt::format("name: '{}' cannot name the output folder out/<name>", bad)});
  }
  EXPECT_EQ(run("name = \"../up\"\n[lattice]\nnx = 4\nny = 4\n[time]\nsteps = 2\n").code, exit_ok);  // (--out given)
  write_text(dir() / "..toml", "[lattice]\nnx = 4\nny = 4\n[time]\nsteps = 2\n");
  EXPECT_EQ(lsm("run ..toml").code, exit_ok);
  EXPECT_TRUE(fs::exists(dir() / "out" / "scenario" / "summary.json"));
}

// A folder where the checkpoint should be is named as such (it was a raw filebuf error).
TEST_F(Cli, CheckpointThatIsAFolderIsNamed) {
  ASSERT_EQ(run(tiny_lattice, "--set output.checkpoint_interval=10").code, exit_ok);
  fs::remove(out_dir() / "checkpoint.lsmc");
  fs::create_directory(out_dir() / "checkpoint.lsmc");
  expect_error(lsm("resume " + quote(out_dir().string())), exit_bad_input, {"checkpoint.lsmc' is a folder, not a file"});
}

// LSM_THREADS that is not a thread count stops in one line (it ran on one thread, unsaid).
TEST_F(Cli, BadThreadCountInTheEnvironmentIsNamed) {
  const char* before = std::getenv("LSM_THREADS");
  const std::string kept = before ? before : "";
  for (const char* bad : {"abc", "0", "-2", "2x", "99999"}) {
    ::setenv("LSM_THREADS", bad, 1);
    const Result r = run(tiny_lattice, "--overwrite");
    expect_error(r, exit_bad_input, {std::string("LSM_THREADS: '") + bad + "' is not a thread count"});
  }
  // --threads gives the count, and plot takes none: the variable is not read there
  EXPECT_EQ(run(tiny_lattice, "--overwrite --threads 2").code, exit_ok);
  EXPECT_EQ(lsm("keys").code, exit_ok);
  ::setenv("LSM_THREADS", "2", 1);
  EXPECT_EQ(run(tiny_lattice, "--overwrite").code, exit_ok);
  if (before) ::setenv("LSM_THREADS", kept.c_str(), 1);
  else ::unsetenv("LSM_THREADS");
}

// ---- --set --------------------------------------------------------------------------------------

TEST_F(Cli, UnknownCommandsTablesAsValuesAndBadTargetsAreNamed) {
  expect_error(lsm("frobnicate"), exit_bad_input, {"unknown command 'frobnicate'"});
  expect_error(run(tiny_lattice, "--set lattice=3"), exit_bad_input, {"'lattice' is a table ([lattice]), not a value"});
  const std::string cal = "calibrate " + quote((fs::path(LSM_SOURCE_DIR) / "examples" / "dem_calibrate.toml").string());
  expect_error(lsm(cal + " --target-E -1 --target-nu 0.2"), exit_bad_input, {"--target-E: must be > 0, got -1"});
  expect_error(lsm(cal + " --target-E 1 --target-nu abc"), exit_bad_input, {"--target-nu: 'abc' is not a number"});
  expect_error(lsm("resume " + quote(scenario("f", tiny_lattice).string())), exit_bad_input, {"is a file, not a folder"});
  expect_error(lsm("calibrate " + quote(scenario("g", tiny_lattice).string()) + " --target-E 1 --target-nu 0.2"),
               exit_bad_input, {"calibrate: the scenario needs a [packing]"});
  // An empty --out (an unset variable) wrote to out/<name> unsaid.
  expect_error(lsm("run " + quote(scenario("h", tiny_lattice).string()) + " --out ''"), exit_bad_input,
               {"--out: the output folder is an empty name"});
  EXPECT_FALSE(fs::exists(dir() / "out"));
}

TEST_F(Cli, SetOfUnknownKeyIsNamed) {
  const Result r = run(tiny_lattice, "--set time.stepz=10");
  expect_error(r, exit_bad_input, {"time.stepz"});
  expect_no_summary(out_dir());
}

TEST_F(Cli, SetOverridesTheScenario) {
  const Result r = run(tiny_lattice, "--set time.steps=10");
  ASSERT_EQ(r.code, exit_ok) << r.err;
  const std::string json = read_text(out_dir() / "summary.json");
  EXPECT_TRUE(std::regex_search(json, std::regex("\"steps\"\\s*:\\s*10\\s*[,}\n]"))) << json;
}

// ---- a good run ---------------------------------------------------------------------------------

TEST_F(Cli, GoodRunWritesEnergyCsvAndSummary) {
  const Result r = run(tiny_lattice);
  ASSERT_EQ(r.code, exit_ok) << r.err;
  EXPECT_EQ(r.err, "");

  const std::string csv = read_text(out_dir() / "energy.csv");
  const std::string header = "step,time,dt,kinetic,elastic,viscous,fracture,heat,work,"
                             "balance_error,balance_error_raw";
  EXPECT_EQ(csv.rfind(header, 0), 0u) << csv.substr(0, csv.find('\n'));

  const std::string json = read_text(out_dir() / "summary.json");
  for (const char* key : {"particles", "steps", "simulated_time", "wall_seconds",
                          "particle_steps_per_second", "energy_balance_error_max",
                          "energy_balance_error_final", "energy_balance_error_raw_max",
                          "broken_bonds", "provenance"})
    EXPECT_TRUE(has_key(json, key)) << key;
  const auto prov = json.find("\"provenance\"");
  ASSERT_NE(prov, std::string::npos);
  for (const char* key : {"version", "git_commit", "build_type", "threads", "seed", "scenario"})
    EXPECT_TRUE(has_key(json, key, prov)) << "provenance." << key;
  EXPECT_TRUE(std::regex_search(json, std::regex("\"particles\"\\s*:\\s*16\\s*[,}\n]"))) << json;
  EXPECT_TRUE(std::regex_search(json, std::regex("\"steps\"\\s*:\\s*20\\s*[,}\n]"))) << json;

  const std::string where = last_line(r.out);
  EXPECT_NE(where.find(out_dir().string()), std::string::npos) << r.out;
}

// summary.json's peak_memory_bytes, and what the model's build costs at its peak beyond the state
// it keeps (195 bytes a particle on the bonded lattice): a copy of the whole model in the runner,
// the bonds grown by doubling and the list of every pair made it 400 (fails with any of them).
TEST_F(Cli, PeakMemoryOfABondedLatticeRunStaysNearItsState) {
  auto peak = [&](int side, const char* name) {
    const fs::path s = scenario(name, fmt::format("[lattice]\nnx = {0}\nny = {0}\n[boundary]\nx = \"periodic\"\n"
                                                  "y = \"periodic\"\n[time]\nsteps = 2\n[output]\nprogress = 0.0\n", side));
    const fs::path out = dir() / name;
    const Result r = lsm("run " + quote(s.string()) + " --out " + quote(out.string()));
    EXPECT_EQ(r.code, exit_ok) << r.err;
    return lsm::test::json_number(read_text(out / "summary.json"), "peak_memory_bytes");
  };
  const double small = peak(16, "small"), large = peak(384, "large");
  const double per_particle = (large - small) / (384.0 * 384.0 - 16.0 * 16.0);
  std::printf("[ figures ] peak memory of a 384 x 384 bonded lattice run: %.0f MB, %.0f bytes a particle "
              "beyond a 16 x 16 run's %.0f MB\n", large / 1e6, per_particle, small / 1e6);
  EXPECT_GT(small, 1e6);
  EXPECT_LE(per_particle, 280.0);
}

TEST_F(Cli, DefaultOutputFolderIsOutSlashScenarioName) {
  const fs::path s = scenario("tiny", tiny_lattice);
  const Result r = lsm("run " + quote(s.string()));
  ASSERT_EQ(r.code, exit_ok) << r.err;
  EXPECT_TRUE(fs::exists(dir() / "out" / "tiny" / "summary.json"));
  EXPECT_TRUE(fs::exists(dir() / "out" / "tiny" / "energy.csv"));
  const std::string where = last_line(r.out);
  EXPECT_NE(where.find("out/tiny"), std::string::npos) << r.out;
}

TEST_F(Cli, LatticeAtRestIsNotARunaway) {
  // Every energy is at round-off level; a relative balance error of it must not stop the run.
  const Result r = run(resting_lattice);
  EXPECT_EQ(r.code, exit_ok) << r.err;
  EXPECT_TRUE(fs::exists(out_dir() / "summary.json"));
}

// ---- help and keys ------------------------------------------------------------------------------

TEST_F(Cli, HelpNamesTheSubcommands) {
  const Result r = lsm("--help");
  EXPECT_EQ(r.code, exit_ok) << r.err;
  for (const char* word : {"run", "keys"}) EXPECT_NE(r.out.find(word), std::string::npos) << word;
}

TEST_F(Cli, RunHelpNamesEveryOption) {
  const Result r = lsm("run --help");
  EXPECT_EQ(r.code, exit_ok) << r.err;
  for (const char* word : {"scenario", "--out", "--overwrite", "--set", "--threads"})
    EXPECT_NE(r.out.find(word), std::string::npos) << word;
}

TEST_F(Cli, KeysPrintsDocsScenarioMdExactly) {
  const Result r = lsm("keys");
  EXPECT_EQ(r.code, exit_ok) << r.err;
  const std::string doc = read_text(fs::path(LSM_SOURCE_DIR) / "docs" / "scenario.md");
  ASSERT_FALSE(doc.empty());
  EXPECT_TRUE(r.out == doc) << "lsm keys differs from docs/scenario.md (regenerate it with `lsm keys`)";
}

}  // namespace
