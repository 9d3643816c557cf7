#pragma once
// Real-time bootstrap: memory locking, SCHED_FIFO and CPU affinity for the control thread.
//
// Policy (libfranka's RealtimeConfig idea): on the robot every requested setting must take effect
// (kEnforce: a failure throws RtSetupError before the loop starts); in CI and on development
// hosts a failure is reported and the loop runs anyway (kWarn). kOff skips everything.
// Each step returns success plus a human-readable message, so callers can log what happened.

#include <cstddef>
#include <stdexcept>
#include <string>
#include <vector>

namespace rhp::config {
class Reader;
}

namespace rhp::rt {

enum class RtPolicy { kEnforce, kWarn, kOff };

struct RtSettings {
  RtPolicy policy = RtPolicy::kWarn;
  /// mlockall(MCL_CURRENT | MCL_FUTURE): no page faults on first touch after start.
  bool lock_memory = true;
  /// SCHED_FIFO priority 1..99 of the control thread; 0 keeps the default scheduler.
  int fifo_priority = 80;
  /// CPU the control thread is pinned to; -1 leaves affinity alone.
  int cpu = -1;
  /// Stack pre-faulted by the control thread before its first cycle, in bytes.
  std::size_t prefault_stack_bytes = std::size_t{256} * 1024;
};

/// Reads `rt:` settings: policy (enforce|warn|off), lock_memory, fifo_priority [0, 99],
/// cpu [-1, 1023], prefault_stack_kib [0, 8192]. Unknown keys are refused.
[[nodiscard]] RtSettings read_rt_settings(const config::Reader& section);

class RtSetupError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct RtStepResult {
  bool ok = false;
  std::string message;
};

/// Process-wide: locks current and future pages in RAM.
[[nodiscard]] RtStepResult lock_memory();
/// Calling thread: SCHED_FIFO at `priority` (1..99).
[[nodiscard]] RtStepResult set_fifo_priority(int priority);
/// Calling thread: pins it to `cpu`.
[[nodiscard]] RtStepResult set_cpu_affinity(int cpu);
/// Calling thread: allowed on exactly the CPUs in `cpus` (non-RT threads: the planner, its
/// workers, the executive). Threads it creates afterwards inherit the set, which is how the
/// planner's pool and a heuristic's intra-op (OpenMP) threads are kept off the control CPU.
[[nodiscard]] RtStepResult set_thread_cpus(const std::vector<int>& cpus);
/// Calling thread: the CPUs it may run on (empty if the query fails).
[[nodiscard]] std::vector<int> thread_cpus();
/// Touches `bytes` of the calling thread's stack so later deep calls do not fault.
void prefault_stack(std::size_t bytes) noexcept;

/// How the running kernel preempts its own code. A SCHED_FIFO thread alone on its CPU still
/// waits for whatever kernel section runs there to end (an interrupt's work, another thread's
/// system call, a kernel thread): on a kernel that does not preempt them (none, voluntary) that
/// wait lasts until the section's next voluntary preemption point, milliseconds at worst, so no
/// priority gives a hard deadline; full and lazy preempt at the end of any non-atomic section,
/// PREEMPT_RT nearly everywhere.
enum class KernelPreemption { kUnknown, kNone, kVoluntary, kFull, kLazy, kRealtime };
[[nodiscard]] const char* to_string(KernelPreemption model) noexcept;

struct KernelPreemptionReport {
  KernelPreemption model = KernelPreemption::kUnknown;
  std::string source;  ///< where the model was read ("/sys/kernel/realtime", ...)
  /// Whether kernel code is preempted for the control thread (full, lazy or PREEMPT_RT).
  [[nodiscard]] bool preemptible() const noexcept;
  /// "kernel preemption: none (from /proc/config.gz ...): ..." with what to do about it.
  [[nodiscard]] std::string message() const;
};

/// The texts a kernel shows of its preemption model (empty: not readable), most telling first:
/// /sys/kernel/realtime ("1" on PREEMPT_RT), /sys/kernel/debug/sched/preempt (the dynamic
/// model in parentheses, "none (voluntary) full"), the `preempt=` boot parameter in
/// /proc/cmdline, the `CONFIG_PREEMPT_*=y` lines of the build configuration (/proc/config.gz),
/// and `uname -v` ("PREEMPT_RT", "PREEMPT_DYNAMIC", "PREEMPT").
struct KernelPreemptionTexts {
  std::string realtime;
  std::string debugfs_preempt;
  std::string cmdline;
  std::string config;
  std::string uname_version;
};
[[nodiscard]] KernelPreemptionReport classify_kernel_preemption(const KernelPreemptionTexts& texts);
/// Reads those texts of the running kernel and classifies them.
[[nodiscard]] KernelPreemptionReport kernel_preemption();

struct RtSetupReport {
  std::vector<RtStepResult> steps;
  [[nodiscard]] bool all_ok() const;
  /// One line per step, "ok: ..." or "FAILED: ...".
  [[nodiscard]] std::string summary() const;
};

/// Applies `settings` to the calling thread (and mlockall to the process). Under kEnforce the
/// first failing step throws RtSetupError with its message; under kWarn failures are only
/// reported; under kOff nothing is done. Call from the control thread itself, before its loop.
RtSetupReport apply_rt_settings(const RtSettings& settings);

}  // namespace rhp::rt
