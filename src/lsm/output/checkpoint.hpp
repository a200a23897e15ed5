#pragma once
// Checkpoints: the complete state of a run in one binary file, so that a resumed run continues
// bit for bit as if it had never stopped. Layout:
//   "LSMCKPT\0" | u32 format version | u64 payload bytes | payload | u64 FNV-1a checksum of payload
// The payload holds the resolved scenario text, the run's progress (energy balance, output file
// lengths, target step) and every member of the Simulation, its Model and its NeighbourList, in
// their exact order (pair and bond order fix the order of force sums). Little-endian, this
// machine's doubles; a checkpoint is for resuming on the same kind of machine.
#include <array>
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "lsm/energy/energy.hpp"
#include "lsm/stepper/simulation.hpp"

namespace lsm {

// 16: a contact's mu_s, mu_d and other_u are an index into a table of friction laws (session 26).
// 15: the experiments' series.csv has a dt column (eebd1cb); a 14's series would not resume whole.
inline constexpr std::uint32_t checkpoint_format_version = 16;
inline constexpr const char* checkpoint_file_name = "checkpoint.lsmc";

// What the run loop needs besides the simulation to go on where it stopped.
struct RunProgress {
  EnergyBalance balance;
  FrictionTotals reported;               // friction totals at the last contacts.csv row
  std::uint64_t energy_csv_bytes = 0;    // lengths of the output files at the checkpoint
  std::uint64_t contacts_csv_bytes = 0;
  std::int64_t target_step = -1;         // the step the run was going to (-1: the end of its stages)
  std::int64_t stage = 0;                // the stage in progress, and its steps done
  std::int64_t stage_step = 0;
  std::array<double, 2> stage_origin{0, 0};  // displacement of the stage's plate at its start
  // Other output files (plates.csv, series.csv, ...) and their lengths at the checkpoint.
  std::vector<std::pair<std::string, std::uint64_t>> files;
  // file_mark of each file at its length: energy.csv, contacts.csv, then `files` (a resume checks
  // that the folder holds the files the checkpoint was written with).
  std::vector<std::uint64_t> marks;
  std::vector<double> experiment;        // Experiment::state()
};

// A fingerprint of the file's last 4 kB before `bytes` (0 when it is shorter than that or unreadable).
std::uint64_t file_mark(const std::filesystem::path& file, std::uint64_t bytes);

struct Checkpoint {
  std::string scenario_toml;             // Config::resolved_toml
  RunProgress progress;
  std::optional<Simulation> sim;
};

std::string encode_checkpoint(std::string_view scenario_toml, const Simulation& sim,
                              const RunProgress& progress);
// Throws InputError naming `source` when the bytes are not a complete, intact checkpoint of this
// format version.
Checkpoint decode_checkpoint(std::string_view bytes, const std::string& source);

// Written atomically: a temporary file beside it, flushed and fsynced, then renamed over it.
void write_checkpoint(const std::filesystem::path& file, std::string_view scenario_toml,
                      const Simulation& sim, const RunProgress& progress);
Checkpoint read_checkpoint(const std::filesystem::path& file);

}  // namespace lsm
