// The stick-slip and gouge experiments through the real `lsm run` (examples/stick-slip.toml,
// examples/gouge.toml at a small size): events whose stress drop is the loading stiffness times
// the slip measured from particle displacements, and a gouge whose energy budget closes.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "process_support.hpp"

namespace lsm {
namespace {

namespace fs = std::filesystem;
using test::json_number;
using test::quote;
using test::read_columns;
using test::read_text;
using test::run_lsm;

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
  // During an event the stress falls by k times the elastic offset released: the slip less what
  // the drive moved meanwhile.
  double slip_sum = 0;
  for (std::size_t e = 0; e < ev[0].size(); ++e) {
    const double released = ev[2][e] - V * ev[1][e];
    const double ratio = ev[3][e] / (k * released);
    std::printf("[ figures ] event %zu at t %.0f: slip %.4f, stress drop %.3e, k x (slip - V dt) %.3e, ratio %.3f\n",
                e, ev[0][e], ev[2][e], ev[3][e], k * released, ratio);
    EXPECT_NEAR(ratio, 1.0, 0.2);
    if (e > 0) slip_sum += ev[2][e];
  }
  // Slip from particle displacements follows the plate over the whole shearing (no slip lost
  // or invented by the measurement), and the events carry it: from the end of the first event to
  // the end of the last, the slip of the events in between matches the plate's travel.
  const double slip_total = json_number(json, "slip_total"), plate = json_number(json, "plate_displacement_total");
  const double between = ev[0].back() + ev[1].back() - (ev[0].front() + ev[1].front());
  std::printf("[ figures ] fault slip %.4f over plate travel %.4f; events 2..n slip %.4f over the plate's %.4f "
              "from the end of the first to the end of the last (ratio %.3f)\n",
              slip_total, plate, slip_sum, V * between, slip_sum / (V * between));
  EXPECT_NEAR(slip_total / plate, 1.0, 0.1);
  EXPECT_NEAR(slip_sum / (V * between), 1.0, 0.1);
  EXPECT_LT(json_number(json, "energy_balance_error_max"), 1e-2);
}

TEST_F(FaultExperiment, GougeShearsWithItsBudgetClosed) {
  const fs::path example = fs::path(LSM_SOURCE_DIR) / "examples" / "gouge.toml";
  const auto r = run_lsm(dir(), "run " + quote(example.string()) +
                                    " -o out --set lattice.nx=32 --set shear.bare_fault=false");
  ASSERT_EQ(r.code, 0) << r.err;
  const std::string json = read_text(dir() / "out" / "summary.json");
  const double mu = json_number(json, "friction_steady"), width = json_number(json, "localisation_width");
  const double balance = json_number(json, "energy_balance_error_max");
  std::printf("[ figures ] gouge: steady friction %.4f (intrinsic mu_d %.2f), heat/work %.3f, width %.3f, "
              "balance error max %.2e\n",
              mu, json_number(json, "friction_intrinsic"), json_number(json, "heat_over_work"), width, balance);
  // The friction of the third and last quarters, reported: at this size and travel the crystalline
  // layer still slips in bursts, so steadiness is not asserted here (see the closing note).
  const auto s = read_columns(dir() / "out" / "series.csv", {"friction"});
  const std::size_t n = s[0].size(), q = n / 4;
  double third = 0, fourth = 0;
  for (std::size_t k = 2 * q; k < 3 * q; ++k) third += s[0][k] / static_cast<double>(q);
  for (std::size_t k = 3 * q; k < n; ++k) fourth += s[0][k] / static_cast<double>(n - 3 * q);
  std::printf("[ figures ] gouge friction, third quarter %.4f, last quarter %.4f\n", third, fourth);
  EXPECT_GT(mu, 0.0);
  // Heat + stored energy + losses = the plates' work, within 1%.
  EXPECT_LT(balance, 1e-2);
  EXPECT_GT(json_number(json, "heat_over_work"), 0.0);
  EXPECT_LT(json_number(json, "heat_over_work"), 1.0);
  EXPECT_GT(width, 0.0);
  const auto prof = read_columns(dir() / "out" / "profile.csv", {"y", "vx"});
  EXPECT_GT(prof[0].size(), 10u);
}

}  // namespace
}  // namespace lsm

namespace lsm {
namespace {

// A staged run stopped part way (SIGTERM) and resumed ends with the same files as one
// that never stopped: the stage, its start and every output file's length are in the checkpoint.
TEST_F(FaultExperiment, StagedRunStoppedAndResumedGivesTheSameOutputs) {
  const fs::path example = fs::path(LSM_SOURCE_DIR) / "examples" / "stick-slip.toml";
  ASSERT_EQ(run_lsm(dir(), "run " + quote(example.string()) + " -o full").code, 0);
  const std::string exe = quote(LSM_EXE);
  const std::string cmd = "cd " + quote(dir().string()) + " && (" + exe + " run " + quote(example.string()) +
                          " -o part > part.log 2>&1 & pid=$!; sleep 0.5; kill -TERM $pid; wait $pid) ; true";
  ASSERT_EQ(std::system(cmd.c_str()), 0);
  const std::string log = read_text(dir() / "part.log");
  if (log.find("stopped at step") == std::string::npos) GTEST_SKIP() << "the run ended before the signal";
  const auto r = run_lsm(dir(), "resume part");
  ASSERT_EQ(r.code, 0) << r.err;
  std::printf("[ figures ] %s", log.substr(log.find("stopped at step")).c_str());
  for (const char* f : {"series.csv", "plates.csv", "events.csv", "energy.csv", "contacts.csv"})
    EXPECT_EQ(read_text(dir() / "part" / f), read_text(dir() / "full" / f)) << f;
  EXPECT_EQ(json_number(read_text(dir() / "part" / "summary.json"), "loading_stiffness"),
            json_number(read_text(dir() / "full" / "summary.json"), "loading_stiffness"));
}

}  // namespace
}  // namespace lsm
