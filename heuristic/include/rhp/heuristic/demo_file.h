#pragma once
// Demonstration files: the RRT's solutions (rrt.h), the input of imitation learning. Torch-free.
//
// Layout, format version 1. Binary, little-endian; u32/u64 unsigned integers, i32 signed, f64
// IEEE-754 doubles, u8 booleans (0 or 1); "str" is a u32 byte count then that many UTF-8 bytes.
//
//   file header (32 bytes)
//     8 bytes  magic "RHPDEMO\n"
//     u32      format version (1)
//     u32      action space: 0 discrete, 1 continuous
//     u32      primitive count of the discrete space (0 continuous)
//     u32      record count
//     f64      discount (gamma) of every return_to_go in the file
//   records, one after another, each:
//     u32      record magic 0x43455244 (bytes "DREC")
//     u32      record index (0, 1, ... in file order)
//     u64      payload bytes
//     u64      FNV-1a 64-bit hash of the payload
//     payload:
//       u64 task seed, i32 task index, u8 solved, i32 expansions, f64 planning wall time (s)
//       str  the task the demonstration was planned in, as JSON (sim::task_to_json_text; under
//            perturbed execution the perturbed task: the World to replay it in)
//       u32  step count, then per step:
//            scene   (see below) the exact state before the action
//            f64 dx, f64 dy, f64 dyaw, u8 jaw (0 keep, 1 open, 2 close)   the action
//            i32 primitive (-1 continuous), f64 x 4 the action vector (DemoStep::vector)
//            f64 reward, f64 return_to_go
//       scene    the state after the last action (solved records, and unsolved ones with
//                steps; an unsolved record without steps holds the start state)
//     scene: f64 table_size_x, table_size_y, region_x, region_y, region_radius, finger_length,
//            finger_width, jaw_open_gap; gripper f64 x, y, yaw, jaw_gap, u8 jaw_closed,
//            i32 grasped; u32 object count, per object u8 shape (0 box, 1 cylinder), f64 size_x,
//            size_y, height, x, y, z, yaw, u8 is_target, u8 dropped.
//
// Unsolved searches are recorded too, so that a collection's solve rate survives a restart and a
// resumed collection knows which tasks it has already tried: an RRT's with no steps, an RHP
// teacher's failed episode with the steps it ran (imitation learns their value, not their
// actions; collect.h keep_failed_episodes).
//
// Reading refuses, with DemoFileError naming the file and the record index and byte offset where
// it applies: a missing or unreadable file, another magic, another format version, another
// action space or primitive count than the reader expects, a record cut short (truncation), a
// checksum that does not match (corruption), a payload that does not parse or leaves bytes over,
// fewer or more records than the header says.

#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

#include "rhp/heuristic/rrt.h"
#include "rhp/sim/action.h"
#include "rhp/sim/types.h"

namespace rhp::heuristic {

constexpr std::uint32_t kDemoFormatVersion = 1;

/// One RRT search of one task, solved or not.
struct Demonstration {
  std::uint64_t task_seed = 0;
  int task_index = 0;
  bool solved = false;
  int expansions = 0;
  double planning_s = 0.0;
  sim::Task task;  ///< the World the demonstration was planned (and replays) in
  std::vector<DemoStep> steps;
  sim::SceneState final_state;
};

/// What a file holds besides its records (and what a reader requires).
struct DemoFileInfo {
  sim::ActionSpaceKind action_space = sim::ActionSpaceKind::kContinuous;
  int primitive_count = 0;  ///< discrete: the space's primitive count; continuous: 0
  double discount = 0.95;
};

class DemoFileError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Writes `demos` to `path` atomically: into `path + ".part"`, flushed, then renamed into place,
/// so a reader (or a resumed collection) never sees a partial file. Throws DemoFileError.
void write_demo_file(const std::string& path, const DemoFileInfo& info,
                     const std::vector<Demonstration>& demos);

/// Reads a file written by write_demo_file and checks that its header matches `expected` (action
/// space, primitive count; the discount is returned, not compared). Throws DemoFileError.
std::vector<Demonstration> read_demo_file(const std::string& path, const DemoFileInfo& expected,
                                          DemoFileInfo* found = nullptr);

/// The demonstration files of a collection directory (`*.rhpdemo`, sorted by name; `.part` files
/// are ignored).
std::vector<std::string> list_demo_files(const std::string& directory);

}  // namespace rhp::heuristic
