// The stick-slip and gouge experiments through the real `lsm run` (examples/stick-slip.toml,
// examples/gouge.toml as they stand): events whose stress drop is the loading stiffness times
// the slip measured from particle displacements, and a gouge whose energy budget closes.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <regex>

#include "process_support.hpp"

namespace lsm {
namespace {

namespace fs = std::filesystem;
using test::json_number;
using test::quote;
using test::read_columns;
using test::read_text;
using test::run_lsm;
using test::same_file;

class FaultExperiment : public test::TempDirTest {};

TEST_F(FaultExperiment, StickSlipEventsDropTheStressByTheStiffnessTimesTheirSlip) {
  const fs::path example = fs::path(LSM_SOURCE_DIR) / "examples" / "stick-slip.toml";
  const auto r = run_lsm(dir(), "run " + quote(example.string()) + " -o out");
  ASSERT_EQ(r.code, 0) << r.err;
  const std::string json = read_text(dir() / "out" / "summary.json");
  const double k = json_number(json, "loading_stiffness"), V = json_number(json, "drive_speed");
  const double n = json_number(json, "events");
  const auto ev = read_columns(dir() / "out" / "events.csv", {"start_time", "duration", "slip", "stress_drop"});
  ASSERT_GE(ev[0].size(), 3u) << "several events";
  EXPECT_EQ(static_cast<double>(ev[0].size()), n);
  // Independent check of k: the lattice's shear modulus over the two blocks' height, mu / H.
  const double mu = std::sqrt(3.0) / 4, H = 31 * std::sqrt(3.0) / 2 - 2 * std::sqrt(3.0) / 2;
  std::printf("[ figures ] %g events, loading stiffness %.5f (mu/H between the plates %.5f), drive %g\n",
              n, k, mu / H, V);
  EXPECT_NEAR(k / (mu / H), 1.0, 0.25);
  // Each event's stress drop is the loading stiffness times its slip. The loading is a spring
  // between the plate and the fault, tau = k (plate - slip): over an event of duration T the plate
  // goes on by V T, so the drop is k (slip - V T), printed beside it. The example's drive is slow
  // enough that V T is a few percent of the slip (events of 40-60 time units), so k x slip holds.
  double slip_sum = 0, slip_but_last = 0;
  for (std::size_t e = 0; e < ev[0].size(); ++e) {
    const double ratio = ev[3][e] / (k * ev[2][e]);
    const double released = ev[2][e] - V * ev[1][e];
    std::printf("[ figures ] event %zu at t %.0f: duration %.0f, slip %.4f (V T %.4f, %.1f%%), stress drop %.3e, "
                "k x slip %.3e, ratio %.3f (to k x (slip - V T): %.3f)\n",
                e, ev[0][e], ev[1][e], ev[2][e], V * ev[1][e], 100 * V * ev[1][e] / ev[2][e], ev[3][e], k * ev[2][e],
                ratio, ev[3][e] / (k * released));
    EXPECT_NEAR(ratio, 1.0, 0.2) << "event " << e;
    EXPECT_LT(V * ev[1][e], 0.1 * ev[2][e]) << "event " << e << " is short beside the recurrence";
    if (e > 0) slip_sum += ev[2][e];
    if (e + 1 < ev[0].size()) slip_but_last += ev[2][e];
  }
  // Slip from particle displacements follows the plate over the whole shearing (no slip lost
  // or invented by the measurement), and the events carry it: from the end of the first event to
  // the end of the last, the slip of the events in between matches the plate's travel.
  const double slip_total = json_number(json, "slip_total"), plate = json_number(json, "plate_displacement_total");
  const double between = ev[0].back() + ev[1].back() - (ev[0].front() + ev[1].front());
  const double starts = ev[0].back() - ev[0].front();
  std::printf("[ figures ] fault slip %.4f over plate travel %.4f; events 2..n slip %.4f over the plate's %.4f "
              "from the end of the first to the end of the last (ratio %.3f); events 1..n-1 over the plate's "
              "travel from the start of the first to the start of the last: ratio %.3f\n",
              slip_total, plate, slip_sum, V * between, slip_sum / (V * between), slip_but_last / (V * starts));
  EXPECT_NEAR(slip_total / plate, 1.0, 0.1);
  EXPECT_NEAR(slip_sum / (V * between), 1.0, 0.1);
  EXPECT_LT(json_number(json, "energy_balance_error_max"), 1e-2);
}

// A rough (self-affine) fault, examples/stick-slip-rough.toml as it stands: it sticks on its bumps
// and slips over them in events rather than wearing them off, and the fault (not a band worn
// beside it) carries the plate's travel.
TEST_F(FaultExperiment, RoughFaultSlipsInSeveralEvents) {
  const fs::path example = fs::path(LSM_SOURCE_DIR) / "examples" / "stick-slip-rough.toml";
  const auto r = run_lsm(dir(), "run " + quote(example.string()) + " -o out");
  ASSERT_EQ(r.code, 0) << r.err;
  const std::string json = read_text(dir() / "out" / "summary.json");
  const double n = json_number(json, "events"), alpha = json_number(json, "size_exponent");
  const double slip = json_number(json, "slip_total"), plate = json_number(json, "plate_displacement_total");
  const double broken = json_number(json, "broken_bonds");
  const auto ev = read_columns(dir() / "out" / "events.csv", {"slip", "stress_drop"});
  std::printf("[ figures ] rough fault: %g events, size exponent %.3f +- %.3f, fault slip %.4f over plate travel %.4f "
              "(%.3f), %g bonds broken, friction_mean %.3f, balance error max %.2e\n",
              n, alpha, json_number(json, "size_exponent_error"), slip, plate, slip / plate, broken,
              json_number(json, "friction_mean"), json_number(json, "energy_balance_error_max"));
  EXPECT_GE(n, 5) << "several stick-slip events";
  EXPECT_EQ(static_cast<double>(ev[0].size()), n);
  for (std::size_t e = 0; e < ev[0].size(); ++e) EXPECT_GT(ev[1][e], 0.0) << "event " << e << " drops the stress";
  EXPECT_TRUE(std::isfinite(alpha));
  EXPECT_GT(alpha, 1.0);
  EXPECT_NEAR(slip / plate, 1.0, 0.1) << "the fault carries the travel";
  EXPECT_LT(broken, 200) << "the bumps are kept, not worn into a band";
  EXPECT_LT(json_number(json, "energy_balance_error_max"), 1e-2);
}

// Resumes a copy of a finished run from its last interval checkpoint (mid-run) and returns the
// checkpoint's step; the copy must then end with the same files as the run itself.
std::int64_t resume_copy(const fs::path& dir, const std::string& run, const std::string& copy) {
  fs::copy(dir / run, dir / copy, fs::copy_options::recursive);
  const auto r = run_lsm(dir, "resume " + copy);
  EXPECT_EQ(r.code, 0) << r.err;
  const auto at = r.err.find(" at step ");
  return at == std::string::npos ? -1 : std::stoll(r.err.substr(at + 9));
}

// The gouge of grains shears as a granular flow: over the last two of four windows of the shearing
// its friction is steady (the windows' means and the linear trend across them within
// shear.steady_tolerance, 10%, of the mean to two standard errors: this small layer's friction
// wanders by 10-20% per r0 of travel, so the outright figures move by more than 0.1 with the last
// bit of any solve; eleven runs with tolerances 1e-7 +- 2% gave trends 0.03-0.58 with errors
// 0.11-0.38, all steady), and heat + stored energy + losses = the plates' work within 1%.
// Resumed from a checkpoint in the steady part, it gives the same profile and figures.
TEST_F(FaultExperiment, GougeReachesASteadyFrictionWithItsBudgetClosed) {
  const fs::path example = fs::path(LSM_SOURCE_DIR) / "examples" / "gouge.toml";
  const auto r = run_lsm(dir(), "run " + quote(example.string()) +
                                    " -o out --set shear.bare_fault=false"
                                    " --set output.checkpoint_interval=3000");
  ASSERT_EQ(r.code, 0) << r.err;
  const std::string json = read_text(dir() / "out" / "summary.json");
  const double mu = json_number(json, "friction_steady"), std = json_number(json, "friction_steady_std");
  const double change = json_number(json, "friction_steady_halves_change"),
               trend = json_number(json, "friction_steady_trend");
  const double change_error = json_number(json, "friction_steady_halves_change_error"),
               trend_error = json_number(json, "friction_steady_trend_error");
  const double width = json_number(json, "localisation_width"), balance = json_number(json, "energy_balance_error_max");
  const double heat = json_number(json, "heat_shear"), work = json_number(json, "work_shear");
  // The windows, recomputed here from series.csv (the shearing: from the sample before the plate
  // moves), each its mean shear stress over its mean normal stress.
  const auto s = read_columns(dir() / "out" / "series.csv", {"plate_displacement", "shear_stress", "normal_stress"});
  std::size_t first = 0;
  while (first + 1 < s[0].size() && s[0][first + 1] == s[0][first]) ++first;
  const std::size_t n = s[0].size() - first;
  double w[4] = {0, 0, 0, 0};
  for (int q = 0; q < 4; ++q) {
    double tau = 0, sigma = 0;
    for (std::size_t k = first + n * q / 4; k < first + n * (q + 1) / 4; ++k) { tau += s[1][k]; sigma += s[2][k]; }
    w[q] = tau / sigma;
  }
  std::printf("[ figures ] gouge: friction windows %.4f %.4f %.4f %.4f; steady %.4f +- %.4f (sample std), "
              "halves differ by %.3f +- %.3f of it, trend %.3f +- %.3f; intrinsic mu_d %.2f; heat/work %.3f; width %.3f; "
              "balance error max %.2e\n",
              w[0], w[1], w[2], w[3], mu, std, change, change_error, trend, trend_error, json_number(json, "friction_intrinsic"), heat / work,
              width, balance);
  EXPECT_TRUE(std::regex_search(json, std::regex("\"steady\"\\s*:\\s*true"))) << "summary.json says steady";
  // The halves of the steady part are the last two windows, recomputed here.
  EXPECT_NEAR(0.5 * (w[2] + w[3]), mu, 0.01 * mu);
  EXPECT_NEAR(std::abs(w[3] - w[2]) / mu, change, 0.01);
  EXPECT_LT(change - 2 * change_error, 0.1) << "the last two windows agree within 10% to two errors";
  EXPECT_LT(trend - 2 * trend_error, 0.1) << "no trend beyond 10% to two errors";
  EXPECT_LT(change_error, 0.5) << "the halves' noise is measured";
  EXPECT_LT(trend_error, 0.5) << "the trend's noise is measured";
  EXPECT_GT(mu, 0.3) << "a layer shears at more than its contacts' dynamic friction";
  // Heat + stored energy + losses = the plates' work, within 1%.
  EXPECT_LT(balance, 1e-2);
  EXPECT_GT(heat / work, 0.0);
  EXPECT_LT(heat / work, 1.0);
  EXPECT_GT(width, 0.0);
  const auto prof = read_columns(dir() / "out" / "profile.csv", {"y", "vx"});
  EXPECT_GT(prof[0].size(), 10u);
  // Resumed from the checkpoint at step 3000 (in the steady part): the same files, profile included.
  const std::int64_t from = resume_copy(dir(), "out", "again");
  std::printf("[ figures ] gouge resumed from step %lld\n", static_cast<long long>(from));
  EXPECT_EQ(from, 3000);
  for (const char* f : {"series.csv", "profile.csv", "profiles.csv", "events.csv", "plates.csv", "energy.csv", "grains.csv"})
    EXPECT_TRUE(same_file(dir() / "again" / f, dir() / "out" / f));
  const std::string again = read_text(dir() / "again" / "summary.json");
  for (const char* key : {"friction_steady", "friction_steady_std", "localisation_width", "heat_over_work"})
    EXPECT_EQ(json_number(again, key), json_number(json, key)) << key;
}

// The bare-fault companion run belongs to the run's end: a run resumed from a mid-run checkpoint
// runs it too, and gets its friction to the bit.
TEST_F(FaultExperiment, ResumedGougeRunsItsBareFaultToo) {
  const fs::path example = fs::path(LSM_SOURCE_DIR) / "examples" / "gouge.toml";
  const auto r = run_lsm(dir(), "run " + quote(example.string()) + " -o out --set output.checkpoint_interval=3000");
  ASSERT_EQ(r.code, 0) << r.err;
  fs::copy(dir() / "out", dir() / "again", fs::copy_options::recursive);
  fs::remove_all(dir() / "again" / "bare_fault");
  const auto again = run_lsm(dir(), "resume again");
  ASSERT_EQ(again.code, 0) << again.err;
  const double mu = json_number(read_text(dir() / "out" / "summary.json"), "friction_bare_fault");
  EXPECT_GT(mu, 0.1);
  EXPECT_EQ(json_number(read_text(dir() / "again" / "summary.json"), "friction_bare_fault"), mu);
  EXPECT_TRUE(same_file(dir() / "again" / "bare_fault" / "series.csv", dir() / "out" / "bare_fault" / "series.csv"));
  EXPECT_TRUE(same_file(dir() / "again" / "series.csv", dir() / "out" / "series.csv"));
}

// Resumed from a checkpoint at its last step (as after a stop in a side run), a run takes no
// sample again: the drive speed that sets the events' threshold comes from the checkpoint.
TEST_F(FaultExperiment, RunResumedAtItsLastStepFindsTheSameEvents) {
  const fs::path example = fs::path(LSM_SOURCE_DIR) / "examples" / "stick-slip.toml";
  ASSERT_EQ(run_lsm(dir(), "run " + quote(example.string()) + " -o full").code, 0);
  const auto r = run_lsm(dir(), "run " + quote(example.string()) + " -o last --set output.checkpoint_interval=51540");
  ASSERT_EQ(r.code, 0) << r.err;
  const auto again = run_lsm(dir(), "resume last");
  ASSERT_EQ(again.code, 0) << again.err;
  const std::string full = read_text(dir() / "full" / "summary.json"), last = read_text(dir() / "last" / "summary.json");
  EXPECT_GT(json_number(full, "events"), 2);
  for (const char* key : {"events", "drive_speed", "size_exponent", "friction_mean"})
    EXPECT_EQ(json_number(last, key), json_number(full, key)) << key;
  for (const char* f : {"events.csv", "series.csv", "energy.csv"})
    EXPECT_TRUE(same_file(dir() / "last" / f, dir() / "full" / f)) << f;
}

// Long (ctest -L long, LSM_LONG_TESTS=ON; DISABLED_ in the default suite): the gouge of
// examples/gouge.toml over 16 r0 of shear on three more seeds and on a layer twice as long
// (128 r0, 8 r0 of shear): each reaches a steady friction by summary.json's criterion (the steady
// part's halves and trend within shear.steady_tolerance to two standard errors), and the seeds'
// and the sizes' steady frictions agree within 15% of their mean.
std::string replaced(std::string text, const std::string& from, const std::string& to) {
  for (auto at = text.find(from); at != std::string::npos; at = text.find(from, at + to.size()))
    text.replace(at, from.size(), to);
  return text;
}

TEST_F(FaultExperiment, DISABLED_GougeIsSteadyOnOtherSeedsAndALongerLayer) {
  const std::string base = read_text(fs::path(LSM_SOURCE_DIR) / "examples" / "gouge.toml");
  struct Case { std::string name; int seed; std::string toml; };
  const std::string longer = replaced(base, "displacement = 8.0", "displacement = 16.0");
  const std::string wide = replaced(replaced(base, "nx = 64", "nx = 128"), "65.0", "129.0");
  const std::vector<Case> cases = {{"seed1", 1, longer}, {"seed2", 2, longer}, {"seed3", 3, longer}, {"wide", 7, wide}};
  std::vector<double> mus;
  for (const Case& c : cases) {
    test::write_text(dir() / (c.name + ".toml"), c.toml);
    const auto r = run_lsm(dir(), "run " + c.name + ".toml -o " + c.name + " --set shear.bare_fault=false --set seed=" +
                                      std::to_string(c.seed));
    ASSERT_EQ(r.code, 0) << r.err;
    const std::string json = read_text(dir() / c.name / "summary.json");
    const double mu = json_number(json, "friction_steady");
    std::printf("[ figures ] gouge %s (seed %d): friction_steady %.4f +- %.4f (sample std); halves %.3f +- %.3f, "
                "trend %.3f +- %.3f (of the mean, 1 SE); strict (both < 0.1): %s; balance error %.2e\n",
                c.name.c_str(), c.seed, mu, json_number(json, "friction_steady_std"),
                json_number(json, "friction_steady_halves_change"), json_number(json, "friction_steady_halves_change_error"),
                json_number(json, "friction_steady_trend"), json_number(json, "friction_steady_trend_error"),
                std::regex_search(json, std::regex("\"steady_strict\"\\s*:\\s*true")) ? "yes" : "no",
                json_number(json, "energy_balance_error_max"));
    EXPECT_TRUE(std::regex_search(json, std::regex("\"steady\"\\s*:\\s*true"))) << c.name;
    EXPECT_LT(json_number(json, "energy_balance_error_max"), 1e-2) << c.name;
    mus.push_back(mu);
  }
  double mean = 0;
  for (double m : mus) mean += m / static_cast<double>(mus.size());
  for (std::size_t q = 0; q < mus.size(); ++q) EXPECT_NEAR(mus[q] / mean, 1.0, 0.15) << cases[q].name;
}

// A staged run resumed from a checkpoint taken during its shear stage ends with the same files as
// the run that never stopped: the stage, its start and every output file's length are in the
// checkpoint. (Deterministic: the run writes checkpoints at a fixed interval, and a copy of its
// folder is resumed from the last one, before the end; SIGINT/SIGTERM stops are tested in
// test_checkpoint_cli.)
TEST_F(FaultExperiment, StagedRunResumedFromAMidRunCheckpointGivesTheSameOutputs) {
  const fs::path example = fs::path(LSM_SOURCE_DIR) / "examples" / "stick-slip.toml";
  ASSERT_EQ(run_lsm(dir(), "run " + quote(example.string()) + " -o full --set output.checkpoint_interval=40000").code, 0);
  const std::int64_t from = resume_copy(dir(), "full", "part");
  std::printf("[ figures ] stick-slip resumed from step %lld\n", static_cast<long long>(from));
  EXPECT_EQ(from, 40000);  // the run has 51,540 steps, its shear stage starts at 1,040
  for (const char* f : {"series.csv", "plates.csv", "events.csv", "energy.csv", "contacts.csv"})
    EXPECT_TRUE(same_file(dir() / "part" / f, dir() / "full" / f));
  EXPECT_EQ(json_number(read_text(dir() / "part" / "summary.json"), "loading_stiffness"),
            json_number(read_text(dir() / "full" / "summary.json"), "loading_stiffness"));
}

}  // namespace
}  // namespace lsm
