// Checkpoint and resume: a restored simulation continues bit for bit; `lsm resume` finishes a run
// with the same outputs as an uninterrupted one; damaged checkpoints are refused; SIGTERM stops a
// run with a checkpoint and SIGKILL loses only the steps after the last periodic one.
#include <gtest/gtest.h>

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "lsm/core/error.hpp"
#include "lsm/output/checkpoint.hpp"
#include "lsm/run/runner.hpp"
#include "lsm/scenario/scenario.hpp"
#include "process_support.hpp"
#include "support.hpp"

namespace {

namespace fs = std::filesystem;
using namespace lsm;

// A bonded block between a floor and a moving, pressing wall, with gravity, friction, viscosity,
// breaking bonds, random initial velocities and the adaptive step: every part of the state.
// (tests/data/moving_wall_block.toml: tests/python/test_module.py runs it too)
const std::string scenario_text =
    lsm::test::read_text(fs::path(LSM_SOURCE_DIR) / "tests" / "data" / "moving_wall_block.toml");

template <class T>
void expect_same(const std::vector<T>& a, const std::vector<T>& b, const char* what) {
  ASSERT_EQ(a.size(), b.size()) << what;
  for (std::size_t k = 0; k < a.size(); ++k) ASSERT_EQ(a[k], b[k]) << what << "[" << k << "]";
}

void run_steps(Simulation& sim, std::int64_t to) {
  while (sim.step_count() < to) {
    const bool sample = (sim.step_count() + 1) % 100 == 0;
    sim.step(sample);
    if (sample) (void)sim.energy();
  }
}

TEST(Checkpoint, RestoredSimulationContinuesBitForBit) {
  const Config c = parse_scenario_string(scenario_text);
  Simulation whole = make_simulation(c);
  run_steps(whole, 3000);

  Simulation first = make_simulation(c);
  run_steps(first, 1500);
  RunProgress progress;
  progress.target_step = 3000;
  first.complete_pair_memory();  // (the serial kicks keep it in the contacts)
  const std::string bytes = encode_checkpoint(c.resolved_toml, first, progress);
  Checkpoint ck = decode_checkpoint(bytes, "memory");
  EXPECT_EQ(ck.scenario_toml, c.resolved_toml);
  EXPECT_EQ(ck.progress.target_step, 3000);
  // The restored state is the saved one, byte for byte.
  EXPECT_EQ(encode_checkpoint(c.resolved_toml, *ck.sim, progress), bytes);
  Simulation resumed = std::move(*ck.sim);
  run_steps(resumed, 3000);

  const auto& a = whole.model().particles;
  const auto& b = resumed.model().particles;
  expect_same(a.x, b.x, "x");
  expect_same(a.y, b.y, "y");
  expect_same(a.vx, b.vx, "vx");
  expect_same(a.vy, b.vy, "vy");
  expect_same(a.fx, b.fx, "fx");
  expect_same(a.fy, b.fy, "fy");
  expect_same(a.heat, b.heat, "heat");
  expect_same(a.broken_bonds, b.broken_bonds, "broken_bonds");
  expect_same(a.gid, b.gid, "gid");
  expect_same(whole.model().bonds.i, resumed.model().bonds.i, "bonds.i");
  expect_same(whole.neighbours().pairs().friction, resumed.neighbours().pairs().friction,
              "pair friction");
  EXPECT_GT(whole.broken_bonds(), 0);
  EXPECT_GT(whole.accounts().heat, 0);
  EXPECT_EQ(whole.broken_bonds(), resumed.broken_bonds());
  EXPECT_EQ(whole.accounts().viscous, resumed.accounts().viscous);
  EXPECT_EQ(whole.accounts().fracture, resumed.accounts().fracture);
  EXPECT_EQ(whole.accounts().heat, resumed.accounts().heat);
  EXPECT_EQ(whole.accounts().work, resumed.accounts().work);
  EXPECT_EQ(whole.accounts().bookkeeping, resumed.accounts().bookkeeping);
  EXPECT_EQ(whole.time(), resumed.time());
  EXPECT_EQ(whole.dt(), resumed.dt());
  EXPECT_EQ(whole.neighbours().builds(), resumed.neighbours().builds());
  EXPECT_EQ(whole.friction_totals().solves, resumed.friction_totals().solves);
  EXPECT_EQ(whole.friction_totals().sweeps, resumed.friction_totals().sweeps);
  const EnergySample ea = whole.energy(), eb = resumed.energy();
  EXPECT_EQ(ea.kinetic, eb.kinetic);
  EXPECT_EQ(ea.elastic, eb.elastic);
}

// A dense frictional packing (more contacts than particles): the kick starting a step starts
// from the warm start the last kick carried (FrictionCarry), which the checkpoint holds, so the
// resumed run's first kick takes it too and the run goes on bit for bit.
TEST(Checkpoint, DensePackingResumesFromTheCarriedWarmStart) {
  const Config c = test::dense_packing();
  Simulation whole = make_simulation(c);
  run_steps(whole, 40);
  EXPECT_EQ(whole.friction_times().carried, 40 - 1);  // every step's first kick but the run's
  Simulation first = make_simulation(c);
  run_steps(first, 20);
  const RunProgress progress;
  first.complete_pair_memory();  // (the serial kicks keep it in the contacts)
  Checkpoint ck = decode_checkpoint(encode_checkpoint(c.resolved_toml, first, progress), "memory");
  Simulation resumed = std::move(*ck.sim);
  run_steps(resumed, 21);
  EXPECT_EQ(resumed.friction_times().carried, 1);
  run_steps(resumed, 40);
  EXPECT_EQ(test::state_bytes(whole), test::state_bytes(resumed));  // particles, pairs, accounts
  EXPECT_GT(whole.accounts().heat, 0.0);
  EXPECT_EQ(whole.friction_totals().sweeps, resumed.friction_totals().sweeps);
}

// A checkpoint whose checksum is right but whose indices point past the particles (edited, and
// its checksum forged) is refused as corrupt instead of crashing the run.
TEST(Checkpoint, IndicesPastTheParticlesAreRefused) {
  const Config c = parse_scenario_string(scenario_text);
  auto refused = [&](auto&& edit, const char* what) {
    Simulation s = make_simulation(c);
    run_steps(s, 10);
    s.complete_pair_memory();
    edit(s.model());
    const std::string bytes = encode_checkpoint(c.resolved_toml, s, RunProgress{});
    try {
      (void)decode_checkpoint(bytes, "forged");
      ADD_FAILURE() << what << ": accepted";
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(what), std::string::npos) << e.what();
    }
  };
  const auto n = static_cast<Index>(make_simulation(c).model().particles.size());
  refused([&](Model& m) { m.bonds.j[3] = n; }, "a bond's particle out of range");
  refused([&](Model& m) { m.bonds.i[0] = -7; }, "a bond's particle out of range");
  refused([&](Model& m) { m.particles.radius.pop_back(); }, "particle arrays of different lengths");
  refused([&](Model& m) { m.particles.motion_group[2] = 99; }, "a particle's plate out of range");
}

// Solves cut off before they converge (two sweeps a pass, no exact solve): the run counts them and
// keeps the largest residual they left (summary.json's friction_unconverged_residual_max), and a
// checkpoint keeps both, so that a resumed run reports the uninterrupted run's figures.
TEST(Checkpoint, UnconvergedSolvesAndTheirResidualSurviveACheckpoint) {
  Config c = test::dense_packing();
  c.friction_max_sweeps = 2;
  c.friction_polish_max = 0;
  Simulation whole = make_simulation(c);
  run_steps(whole, 20);
  const FrictionTotals& w = whole.friction_totals();
  EXPECT_GT(w.unconverged, 0);
  EXPECT_GT(w.unconverged_residual, c.friction_tolerance);
  Simulation first = make_simulation(c);
  run_steps(first, 10);
  const RunProgress progress;
  first.complete_pair_memory();  // (the serial kicks keep it in the contacts)
  Checkpoint ck = decode_checkpoint(encode_checkpoint(c.resolved_toml, first, progress), "memory");
  EXPECT_EQ(ck.sim->friction_totals().unconverged_residual, first.friction_totals().unconverged_residual);
  Simulation resumed = std::move(*ck.sim);
  run_steps(resumed, 20);
  EXPECT_EQ(resumed.friction_totals().unconverged, w.unconverged);
  EXPECT_EQ(resumed.friction_totals().unconverged_residual, w.unconverged_residual);
}

// A build that finds the last one's contacts still touching rewrites their geometry and memory
// alone (refill_contacts); a checkpoint read back makes the next build a full one. Resumed from a
// checkpoint before every step, the packing takes only full builds and must reach the bits of the
// uninterrupted run, which keeps its contacts at nearly every build.
TEST(Checkpoint, KeptContactsGiveTheBitsOfFullBuilds) {
  const Config c = test::dense_packing();
  Simulation whole = make_simulation(c);
  run_steps(whole, 12);
  EXPECT_GT(whole.friction_times().kept, 6);  // (not the first, nor a step whose contacts changed)
  const RunProgress progress;
  Simulation each = make_simulation(c);
  for (std::int64_t s = 0; s < 12; ++s) {
    each.complete_pair_memory();  // (the serial kicks keep it in the contacts)
    Checkpoint ck = decode_checkpoint(encode_checkpoint(c.resolved_toml, each, progress), "memory");
    each = std::move(*ck.sim);
    run_steps(each, s + 1);
    EXPECT_EQ(each.friction_times().kept, 0);
  }
  EXPECT_EQ(test::state_bytes(whole), test::state_bytes(each));  // particles, pairs, accounts
}

// ---- through the command line ----

using lsm::test::quote;
using lsm::test::read_text;
using lsm::test::same_file;
using lsm::test::Result;

// summary.json without the wall-clock figures (friction_seconds among them), the invocation's
// contact_builds (a resumed run's first is a full build), particle_sorts (the invocation's) and the provenance (which holds time.steps).
std::string figures(const fs::path& summary) {
  std::istringstream in(read_text(summary));
  std::string line, out;
  int skip_depth = 0;
  while (std::getline(in, line)) {
    if (skip_depth > 0) {
      for (char ch : line) skip_depth += ch == '{' ? 1 : ch == '}' ? -1 : 0;
      continue;
    }
    if (line.find("\"provenance\"") != std::string::npos ||
        line.find("\"friction_seconds\"") != std::string::npos ||
        line.find("\"contact_builds\"") != std::string::npos) {
      skip_depth = 1;
      continue;
    }
    if (line.find("wall_seconds") != std::string::npos || line.find("\"particle_sorts\"") != std::string::npos ||
        line.find("per_second") != std::string::npos || line.find("\"peak_memory_bytes\"") != std::string::npos)
      continue;
    out += line + "\n";
  }
  return out;
}

class CheckpointCli : public test::TempDirTest {
 protected:
  void SetUp() override {
    TempDirTest::SetUp();
    std::ofstream(dir() / "s.toml") << scenario_text;
  }

  Result lsm(const std::string& args) const { return ::lsm::test::run_lsm(dir(), args); }

  // Starts `lsm run s.toml --out DIR ARGS...` in the background, stderr to DIR.err.
  pid_t start(const std::string& out, const std::vector<std::string>& extra) const {
    const pid_t pid = ::fork();
    if (pid == 0) {
      if (::chdir(dir().c_str()) != 0) ::_exit(127);
      const std::string err = out + ".err";
      std::FILE* e = std::freopen(err.c_str(), "w", stderr);
      std::FILE* o = std::freopen("/dev/null", "w", stdout);
      (void)e; (void)o;
      std::vector<std::string> args = {LSM_EXE, "run", "s.toml", "--out", out};
      args.insert(args.end(), extra.begin(), extra.end());
      std::vector<char*> argv;
      for (auto& a : args) argv.push_back(a.data());
      argv.push_back(nullptr);
      ::execv(LSM_EXE, argv.data());
      ::_exit(127);
    }
    return pid;
  }

  static int wait_for(pid_t pid, bool* signalled = nullptr) {
    int status = 0;
    ::waitpid(pid, &status, 0);
    if (signalled) *signalled = WIFSIGNALED(status);
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  }
};

TEST_F(CheckpointCli, ResumeGivesTheOutputsOfAnUninterruptedRun) {
  ASSERT_EQ(lsm("run s.toml --out full").code, 0);
  const Result half =
      lsm("run s.toml --out part --set time.steps=2000 --set output.checkpoint_interval=1000");
  ASSERT_EQ(half.code, 0) << half.err;
  ASSERT_TRUE(fs::exists(dir() / "part" / checkpoint_file_name));
  const Result r = lsm("resume part --steps 2000");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(figures(dir() / "part" / "summary.json"), figures(dir() / "full" / "summary.json"));
  EXPECT_NE(figures(dir() / "full" / "summary.json").find("\"steps\" : 4000"), std::string::npos);
  EXPECT_TRUE(same_file(dir() / "part" / "energy.csv", dir() / "full" / "energy.csv"));
  EXPECT_TRUE(same_file(dir() / "part" / "contacts.csv", dir() / "full" / "contacts.csv"));
  // The resumed run's speed is of the 2,000 steps it made, in its own wall time.
  const std::string summary = read_text(dir() / "part" / "summary.json");
  auto number = [&](const std::string& key) {
    std::smatch m;
    EXPECT_TRUE(std::regex_search(summary, m, std::regex("\"" + key + "\" : ([-+0-9.eE]+)"))) << key;
    return m.size() > 1 ? std::stod(m[1]) : 0.0;
  };
  const double wall = number("wall_seconds");
  ASSERT_GT(wall, 0.0);
  EXPECT_NEAR(number("particle_steps_per_second"), number("particles") * 2000.0 / wall,
              1e-6 * number("particles") * 2000.0 / wall);
}

TEST_F(CheckpointCli, DamagedCheckpointsAreRefusedWithOneLine) {
  ASSERT_EQ(lsm("run s.toml --out r --set time.steps=500 --set output.checkpoint_interval=500").code,
            0);
  const fs::path ck = dir() / "r" / checkpoint_file_name;
  const std::string good = read_text(ck);
  ASSERT_GT(good.size(), 1000u);
  auto put = [&](const std::string& bytes) { std::ofstream(ck, std::ios::binary) << bytes; };
  auto refused = [&](const std::string& why) {
    const Result r = lsm("resume r");
    EXPECT_EQ(r.code, exit_bad_input) << why;
    EXPECT_EQ(r.err.rfind("lsm: error: ", 0), 0u) << r.err;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
    EXPECT_NE(r.err.find("r/checkpoint.lsmc"), std::string::npos) << r.err;
    EXPECT_NE(r.err.find(why), std::string::npos) << r.err;
    EXPECT_FALSE(fs::exists(dir() / "r" / "summary.json"));
  };
  std::string flipped = good;
  flipped[good.size() / 2] = static_cast<char>(flipped[good.size() / 2] ^ 0x10);
  fs::remove(dir() / "r" / "summary.json");
  put(flipped);
  refused("corrupt");
  put(good.substr(0, good.size() / 2));
  refused("truncated");
  put(good.substr(0, 5));
  refused("truncated");
  std::string version = good;
  version[8] = 99;
  put(version);
  refused("format version 99");
  fs::remove(ck);
  refused("not found");
  put(good);
  EXPECT_EQ(lsm("resume r --steps 100").code, 0);
  EXPECT_TRUE(fs::exists(dir() / "r" / "summary.json"));
}

// A checkpoint put into another run's folder is refused before any file there is cut: the
// folder's CSVs are not the ones it was written with.
TEST_F(CheckpointCli, ResumeRefusesAnotherRunsFilesAndCutsNothing) {
  ASSERT_EQ(lsm("run s.toml --out a --set time.steps=1000 --set output.checkpoint_interval=500").code, 0);
  ASSERT_EQ(lsm("run s.toml --out b --set time.steps=1500 --set bond.k=1.1 --set output.checkpoint_interval=500").code, 0);
  const std::string energy = read_text(dir() / "b" / "energy.csv"), contacts = read_text(dir() / "b" / "contacts.csv");
  fs::copy_file(dir() / "a" / checkpoint_file_name, dir() / "b" / checkpoint_file_name,
                fs::copy_options::overwrite_existing);
  const Result r = lsm("resume b --steps 500");
  EXPECT_EQ(r.code, exit_bad_input);
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  EXPECT_NE(r.err.find("b/energy.csv' is not the file the checkpoint (step 1000) was written with"), std::string::npos) << r.err;
  EXPECT_EQ(read_text(dir() / "b" / "energy.csv"), energy);
  EXPECT_EQ(read_text(dir() / "b" / "contacts.csv"), contacts);
  EXPECT_TRUE(fs::exists(dir() / "b" / "summary.json"));  // (b's own, of its finished run)
  // A file the checkpoint lists that is missing: refused, the others not cut either.
  fs::copy_file(dir() / "a" / "energy.csv", dir() / "b" / "energy.csv", fs::copy_options::overwrite_existing);
  fs::remove(dir() / "b" / "contacts.csv");
  const std::string before = read_text(dir() / "b" / "energy.csv");
  EXPECT_EQ(lsm("resume b --steps 500").code, exit_bad_input);
  EXPECT_EQ(read_text(dir() / "b" / "energy.csv"), before);
}

// The checkpoint of a run made in code (no scenario of its own: dem-compare's runs, a gouge's
// bare-fault companion, stopped by a signal) is refused in one line naming what it is (it said
// "scenario 'checkpoint scenario' has no particles").
TEST_F(CheckpointCli, CheckpointOfARunMadeInCodeIsRefusedByName) {
  ASSERT_EQ(lsm("run s.toml --out made --set time.steps=100 --set output.checkpoint_interval=100").code, 0);
  const fs::path file = dir() / "made" / checkpoint_file_name;
  Checkpoint ck = read_checkpoint(file);
  write_checkpoint(file, "", *ck.sim, ck.progress);
  const Result r = lsm("resume made --steps 10");
  EXPECT_EQ(r.code, exit_bad_input);
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  EXPECT_NE(r.err.find("is the checkpoint of a run made in code"), std::string::npos) << r.err;
}

// A finished run resumed with --steps that end it before its end is refused, its files untouched
// (--steps counts from the last checkpoint, here 500 steps before the end: it cut the run back
// to step 1100 and replaced its summary, unsaid); --steps past the end goes on.
TEST_F(CheckpointCli, FinishedRunIsNotCutBackByAShortResume) {
  ASSERT_EQ(lsm("run s.toml --out fin --set time.steps=1500 --set output.checkpoint_interval=1000").code, 0);
  const std::string energy = read_text(dir() / "fin" / "energy.csv"), summary = read_text(dir() / "fin" / "summary.json");
  const Result r = lsm("resume fin --steps 100");
  EXPECT_EQ(r.code, exit_bad_input);
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  EXPECT_NE(r.err.find("is complete at step 1500 and its last checkpoint is of step 1000: --steps 100 would end it "
                       "at step 1100"), std::string::npos) << r.err;
  EXPECT_EQ(read_text(dir() / "fin" / "energy.csv"), energy);
  EXPECT_EQ(read_text(dir() / "fin" / "summary.json"), summary);
  const Result on = lsm("resume fin --steps 700");
  ASSERT_EQ(on.code, 0) << on.err;
  const Result full = lsm("run s.toml --out full --set time.steps=1700 --set output.checkpoint_interval=1000");
  ASSERT_EQ(full.code, 0) << full.err;
  EXPECT_TRUE(same_file(dir() / "fin" / "energy.csv", dir() / "full" / "energy.csv"));
}

// A long run of the same scenario (it gets far, but not too far, in about a second).
const std::vector<std::string> long_run = {"--set", "time.steps=100000000", "--set",
                                           "output.energy_interval=1000"};

std::int64_t step_in(const std::string& text, const std::regex& re) {
  std::smatch m;
  if (!std::regex_search(text, m, re)) return -1;
  return std::stoll(m[1]);
}

TEST_F(CheckpointCli, SigtermWritesACheckpointAndResumeFinishesTheRun) {
  const pid_t pid = start("long", long_run);
  // energy.csv appears once the run has its signal handlers; then let it step for a while.
  for (int k = 0; k < 3000 && !fs::exists(dir() / "long" / "energy.csv"); ++k)
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  std::this_thread::sleep_for(std::chrono::milliseconds(700));
  ::kill(pid, SIGTERM);
  ASSERT_EQ(wait_for(pid), exit_interrupted);
  const std::string err = read_text(dir() / "long.err");
  const std::int64_t n = step_in(err, std::regex(R"(lsm: stopped at step (\d+) \(SIGTERM\); resume with: lsm resume long)"));
  ASSERT_GT(n, 0) << err;
  EXPECT_FALSE(fs::exists(dir() / "long" / "summary.json"));
  ASSERT_TRUE(fs::exists(dir() / "long" / checkpoint_file_name));
  const Checkpoint ck = read_checkpoint(dir() / "long" / checkpoint_file_name);
  EXPECT_EQ(ck.sim->step_count(), n);

  const Result r = lsm("resume long --steps 1500");
  ASSERT_EQ(r.code, 0) << r.err;
  const Result full = lsm("run s.toml --out full --set time.steps=" + std::to_string(n + 1500) +
                          " --set output.energy_interval=1000");
  ASSERT_EQ(full.code, 0) << full.err;
  EXPECT_EQ(figures(dir() / "long" / "summary.json"), figures(dir() / "full" / "summary.json"));
  EXPECT_TRUE(same_file(dir() / "long" / "energy.csv", dir() / "full" / "energy.csv"));
}

// An experiment's own series (the elastic one's series.csv) is on disk at each checkpoint, and a
// run killed after one resumes to the uninterrupted run's file: the rows of the killed run's
// buffer up to the checkpoint are there, its rows after it are gone.
TEST_F(CheckpointCli, SigkilledElasticRunResumesToTheSameSeries) {
  {
    std::ifstream in(fs::path(LSM_SOURCE_DIR) / "examples" / "elastic.toml");
    std::ofstream(dir() / "s.toml") << in.rdbuf();
  }
  ASSERT_EQ(lsm("run s.toml --out full --set output.checkpoint_interval=1000").code, 0);
  const pid_t pid = start("killed", {"--set", "output.checkpoint_interval=1000"});
  const fs::path ck = dir() / "killed" / checkpoint_file_name;
  for (int k = 0; k < 20000 && !fs::exists(ck); ++k) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  ::kill(pid, SIGKILL);
  bool signalled = false;
  wait_for(pid, &signalled);
  ASSERT_TRUE(signalled) << "the run ended before it could be killed";
  ASSERT_TRUE(fs::exists(ck));
  const Result r = lsm("resume killed");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_TRUE(same_file(dir() / "killed" / "series.csv", dir() / "full" / "series.csv"));
  EXPECT_TRUE(same_file(dir() / "killed" / "energy.csv", dir() / "full" / "energy.csv"));
}

// A stop signal's checkpoint is checked for runaway energy as a planned one is: a run whose
// energy ran away after its last sample (every 10^7 steps here; the balance error passes 0.5 at
// step 544 and the motion stays bounded) stops as unstable at the signal and writes no
// checkpoint of the blown-up state (it wrote one and said to resume from it).
TEST_F(CheckpointCli, SignalStopOfARunawayRunWritesNoCheckpointOfIt) {
  std::ofstream(dir() / "s.toml") << "name = \"b\"\n[lattice]\nnx = 16\nny = 16\n[output]\nprogress = 0.0\n";
  const pid_t pid = start("away", {"--set", "bond.eps_c=0.05", "--set", "contact.k=40.0", "--set",
                                   "initial.velocity_rms=0.05", "--set", "time.steps=100000000", "--set",
                                   "output.energy_interval=10000000"});
  for (int k = 0; k < 3000 && !fs::exists(dir() / "away" / "energy.csv"); ++k)
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  std::this_thread::sleep_for(std::chrono::milliseconds(700));  // (about 10^5 steps a second)
  ::kill(pid, SIGTERM);
  EXPECT_EQ(wait_for(pid), exit_unstable);
  const std::string err = read_text(dir() / "away.err");
  EXPECT_NE(err.find("runaway energy"), std::string::npos) << err;
  EXPECT_EQ(err.find("resume with"), std::string::npos) << err;
  EXPECT_FALSE(fs::exists(dir() / "away" / checkpoint_file_name));
  EXPECT_FALSE(fs::exists(dir() / "away" / "summary.json"));
}


// A folder a run is writing is held: a resume or a run with --overwrite into it is refused in one
// line (they interleaved their rows with its before, both ending with exit 0); once the run has
// stopped, the resume goes ahead.
TEST_F(CheckpointCli, FolderOfARunningRunIsRefusedToOtherRuns) {
  std::vector<std::string> args = long_run;
  args.insert(args.end(), {"--set", "output.checkpoint_interval=5000"});
  const pid_t pid = start("busy", args);
  const fs::path ck = dir() / "busy" / checkpoint_file_name;
  for (int k = 0; k < 3000 && !fs::exists(ck); ++k) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  ASSERT_TRUE(fs::exists(ck));
  const Result resume = lsm("resume busy");
  const Result again = lsm("run s.toml --out busy --overwrite --set time.steps=100");
  ::kill(pid, SIGTERM);
  ASSERT_EQ(wait_for(pid), exit_interrupted);
  for (const Result* r : {&resume, &again}) {
    EXPECT_EQ(r->code, exit_bad_input) << r->err;
    EXPECT_EQ(r->err, "lsm: error: output folder 'busy' is in use by another lsm run or resume; wait for it to end "
                      "(or stop it) before writing there\n");
  }
  EXPECT_FALSE(fs::exists(dir() / "busy" / "summary.json"));
  const Result after = lsm("resume busy --steps 10");
  EXPECT_EQ(after.code, 0) << after.err;
  EXPECT_TRUE(fs::exists(dir() / "busy" / "summary.json"));
}

TEST_F(CheckpointCli, SigkillLosesOnlyTheStepsAfterTheLastCheckpoint) {
  std::vector<std::string> args = long_run;
  args.insert(args.end(), {"--set", "output.checkpoint_interval=5000"});
  const pid_t pid = start("killed", args);
  const fs::path ck = dir() / "killed" / checkpoint_file_name;
  for (int k = 0; k < 3000 && !fs::exists(ck); ++k)
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  ::kill(pid, SIGKILL);
  bool signalled = false;
  wait_for(pid, &signalled);
  EXPECT_TRUE(signalled);
  ASSERT_TRUE(fs::exists(ck));
  EXPECT_FALSE(fs::exists(dir() / "killed" / "summary.json"));

  const Result r = lsm("resume killed --steps 2500");
  ASSERT_EQ(r.code, 0) << r.err;
  const std::int64_t n = step_in(r.err, std::regex(R"(resuming killed at step (\d+))"));
  ASSERT_GT(n, 0) << r.err;
  EXPECT_EQ(n % 5000, 0);
  std::vector<std::string> full_args = {"run s.toml --out full --set time.steps=" +
                                        std::to_string(n + 2500)};
  const Result full = lsm(full_args[0] + " --set output.energy_interval=1000 "
                                         "--set output.checkpoint_interval=5000");
  ASSERT_EQ(full.code, 0) << full.err;
  EXPECT_EQ(figures(dir() / "killed" / "summary.json"), figures(dir() / "full" / "summary.json"));
  // The rows the killed run wrote after its checkpoint are gone.
  EXPECT_TRUE(same_file(dir() / "killed" / "energy.csv", dir() / "full" / "energy.csv"));
  EXPECT_TRUE(same_file(dir() / "killed" / "contacts.csv", dir() / "full" / "contacts.csv"));
}

}  // namespace
