#pragma once
// Where rhpd's scenes come from (daemon.scene_source), behind one interface: the executive reads
// the newest observation through rt::SceneSource::latest(); the daemon's task runner asks the
// source to lay out a task's scene and, where the source has one, for the ground truth.
//
//  - LocalCellSource ("simulated"): a CellWorld inside rhpd whose tool follows the joints the
//    CANopen master measures (position actual of the drives): the virtual cell without a
//    process of its own, for hosts where only the daemon runs.
//  - RemoteCellSource ("virtual-cell"): the scene service of `rhp virtual-cell`
//    (rhp/app/virtual_cell.h) over its Unix socket; the world follows the virtual drives.
// Camera perception (no ground truth, no lay-out: a person sets the table) joins behind the
// same interface.
//
// Threads: prepare(), lay_out(), clear(), truth() and latest() are called by the daemon's cell
// thread only (the executive's step() runs there too).

#include <memory>
#include <optional>
#include <string>

#include "rhp/app/cell_world.h"
#include "rhp/rt/decision_source.h"
#include "rhp/sim/task.h"

namespace rhp::app {

class CellSceneSourceError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// A task's target region when the request overrides the task's own (m, table frame).
struct RegionOverride {
  std::optional<double> x;
  std::optional<double> y;
  std::optional<double> radius;
};

/// The camera frame an observation came from: its sequence, capture stamp and the time its
/// perception finished (runtime clock, ns).
struct FrameStamp {
  std::uint64_t sequence = 0;
  std::int64_t capture_ns = 0;
  std::int64_t perceived_ns = 0;
};

class CellSceneSource : public rt::SceneSource {
 public:
  /// Task `index` as the cell's catalogue describes it: object shapes with the priors of their
  /// masses and frictions, the region, the tool's start pose (table frame). The table is clear
  /// until lay_out(). Throws CellSceneSourceError.
  virtual sim::Task prepare(int index, const RegionOverride& region) = 0;
  /// Lays out the prepared task (the tool must be at its start pose). Throws
  /// CellSceneSourceError with the source's reason.
  virtual void lay_out() = 0;
  virtual void clear() = 0;
  /// The executed world exactly, where the source has one (virtual cells); false otherwise.
  /// `at_rest`: objects still and no jaw motion running.
  virtual bool truth(scene::SceneState& out, bool& at_rest) = 0;
  [[nodiscard]] virtual std::string describe() const = 0;
  /// The frame behind the scene latest() returned last, where the source sees through a camera.
  [[nodiscard]] virtual std::optional<FrameStamp> last_returned_frame() const {
    return std::nullopt;
  }
};

/// The in-process virtual cell; `joints` reads the master's measured joints (any thread).
[[nodiscard]] std::unique_ptr<CellSceneSource> make_local_cell_source(
    const std::string& cell_path, std::uint64_t task_seed, CellWorld::JointReader joints);
/// The scene service of `rhp virtual-cell` at `socket_path`; `timeout_ms` bounds each request.
[[nodiscard]] std::unique_ptr<CellSceneSource> make_remote_cell_source(
    const std::string& socket_path, int timeout_ms = 2000);

}  // namespace rhp::app
