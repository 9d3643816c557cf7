#include "rhp/rt/rt_setup.h"

#include <malloc.h>
#include <pthread.h>
#include <sched.h>
#include <sys/mman.h>
#include <sys/utsname.h>
#include <zlib.h>

#include <cerrno>
#include <cstring>
#include <fstream>
#include <sstream>

#include "rhp/config/reader.h"

namespace rhp::rt {

RtSettings read_rt_settings(const config::Reader& section) {
  section.reject_unknown_keys(
      {"policy", "lock_memory", "fifo_priority", "cpu", "prefault_stack_kib"});
  RtSettings s;
  const std::string policy = section.choice("policy", "warn", {"enforce", "warn", "off"});
  s.policy = policy == "enforce" ? RtPolicy::kEnforce
             : policy == "off"   ? RtPolicy::kOff
                                 : RtPolicy::kWarn;
  s.lock_memory = section.boolean("lock_memory", true);
  s.fifo_priority = section.integer("fifo_priority", 80, 0, 99);
  s.cpu = section.integer("cpu", -1, -1, 1023);
  s.prefault_stack_bytes =
      static_cast<std::size_t>(section.integer("prefault_stack_kib", 256, 0, 8192)) * 1024;
  return s;
}

RtStepResult lock_memory() {
  // The heap keeps what it has, locked or not: every munmap or trim by another thread of this
  // process (the planner frees roll-out memory all the time) makes the kernel flush the TLB of
  // each CPU that runs one of its threads, the control thread's included (an interrupt there on
  // bare metal). Measured beside the planner at 250 Hz (rt-bench --planner, 60 s runs on a
  // 2-vCPU VM): wake-up p99 2.2x and 5.4x cyclictest with 3 and 2 overruns without this; 0.94x,
  // 1.8x and 2.5x with 0, 0 and 1 overruns with it. Within the runs' spread, not yet a cure.
  (void)mallopt(M_MMAP_MAX, 0);         // large blocks from the heap, not from mmap
  (void)mallopt(M_TRIM_THRESHOLD, -1);  // never give the heap's top back
  if (mlockall(MCL_CURRENT | MCL_FUTURE) != 0) {
    return {false, std::string("mlockall(MCL_CURRENT|MCL_FUTURE) failed: ") + std::strerror(errno)};
  }
  return {true, "memory locked (mlockall), heap never returned to the system"};
}

RtStepResult set_fifo_priority(int priority) {
  if (priority < 1 || priority > 99) {
    return {false, "SCHED_FIFO priority " + std::to_string(priority) + " outside [1, 99]"};
  }
  sched_param param{};
  param.sched_priority = priority;
  const int rc = pthread_setschedparam(pthread_self(), SCHED_FIFO, &param);
  if (rc != 0) {
    return {false,
            "SCHED_FIFO priority " + std::to_string(priority) + " refused: " + std::strerror(rc)};
  }
  return {true, "SCHED_FIFO priority " + std::to_string(priority)};
}

RtStepResult set_cpu_affinity(int cpu) {
  if (cpu < 0 || cpu >= CPU_SETSIZE) {
    return {false,
            "CPU " + std::to_string(cpu) + " outside [0, " + std::to_string(CPU_SETSIZE) + ")"};
  }
  cpu_set_t set;
  CPU_ZERO(&set);
  CPU_SET(cpu, &set);
  const int rc = pthread_setaffinity_np(pthread_self(), sizeof(set), &set);
  if (rc != 0) {
    return {false, "pinning to CPU " + std::to_string(cpu) + " refused: " + std::strerror(rc)};
  }
  return {true, "pinned to CPU " + std::to_string(cpu)};
}

RtStepResult set_thread_cpus(const std::vector<int>& cpus) {
  if (cpus.empty()) return {false, "empty CPU set"};
  cpu_set_t set;
  CPU_ZERO(&set);
  std::string names;
  for (const int cpu : cpus) {
    if (cpu < 0 || cpu >= CPU_SETSIZE) {
      return {false,
              "CPU " + std::to_string(cpu) + " outside [0, " + std::to_string(CPU_SETSIZE) + ")"};
    }
    CPU_SET(cpu, &set);
    names += (names.empty() ? "" : ",") + std::to_string(cpu);
  }
  const int rc = pthread_setaffinity_np(pthread_self(), sizeof(set), &set);
  if (rc != 0) return {false, "placing on CPUs {" + names + "} refused: " + std::strerror(rc)};
  return {true, "placed on CPUs {" + names + "}"};
}

std::vector<int> thread_cpus() {
  cpu_set_t set;
  CPU_ZERO(&set);
  std::vector<int> cpus;
  if (pthread_getaffinity_np(pthread_self(), sizeof(set), &set) != 0) return cpus;
  for (int cpu = 0; cpu < CPU_SETSIZE; ++cpu)
    if (CPU_ISSET(cpu, &set)) cpus.push_back(cpu);
  return cpus;
}

void prefault_stack(std::size_t bytes) noexcept {
  if (bytes == 0) {
    return;
  }
  // A VLA is not standard C++; alloca is the usual way to touch stack pages without recursion.
  auto* stack = static_cast<volatile unsigned char*>(__builtin_alloca(bytes));
  for (std::size_t i = 0; i < bytes; i += 4096) {
    stack[i] = 0;
  }
}

const char* to_string(KernelPreemption model) noexcept {
  switch (model) {
    case KernelPreemption::kNone:
      return "none";
    case KernelPreemption::kVoluntary:
      return "voluntary";
    case KernelPreemption::kFull:
      return "full";
    case KernelPreemption::kLazy:
      return "lazy";
    case KernelPreemption::kRealtime:
      return "PREEMPT_RT";
    case KernelPreemption::kUnknown:
      break;
  }
  return "unknown";
}

bool KernelPreemptionReport::preemptible() const noexcept {
  return model == KernelPreemption::kFull || model == KernelPreemption::kLazy ||
         model == KernelPreemption::kRealtime;
}

std::string KernelPreemptionReport::message() const {
  std::string out = std::string("kernel preemption: ") + to_string(model);
  if (!source.empty()) out += " (" + source + ")";
  if (preemptible()) return out;
  return out +
         ": kernel code running on the control CPU keeps it until the code's next voluntary "
         "preemption point, which can take milliseconds whatever the thread's priority; boot a "
         "PREEMPT_DYNAMIC kernel with preempt=full, or run a PREEMPT_RT kernel (Debian: "
         "linux-image-rt-amd64)";
}

namespace {

bool model_named(const std::string& word, KernelPreemption& model) {
  if (word == "none")
    model = KernelPreemption::kNone;
  else if (word == "voluntary")
    model = KernelPreemption::kVoluntary;
  else if (word == "full")
    model = KernelPreemption::kFull;
  else if (word == "lazy")
    model = KernelPreemption::kLazy;
  else
    return false;
  return true;
}

bool has_line(const std::string& text, const std::string& line) {
  std::istringstream in(text);
  std::string l;
  while (std::getline(in, l))
    if (l == line) return true;
  return false;
}

bool has_word(const std::string& text, const std::string& word) {
  std::istringstream in(text);
  std::string w;
  while (in >> w)
    if (w == word) return true;
  return false;
}

std::string read_text(const char* path) {
  std::ifstream in(path);
  std::ostringstream out;
  out << in.rdbuf();
  return in ? out.str() : std::string();
}

std::string read_gzip_text(const char* path) {
  gzFile file = gzopen(path, "rb");
  if (file == nullptr) return {};
  std::string out;
  char buffer[8192];
  int n = 0;
  while ((n = gzread(file, buffer, sizeof buffer)) > 0)
    out.append(buffer, static_cast<std::size_t>(n));
  const bool failed = n < 0;
  gzclose(file);
  return failed ? std::string() : out;
}

}  // namespace

KernelPreemptionReport classify_kernel_preemption(const KernelPreemptionTexts& t) {
  KernelPreemptionReport r;
  if (t.realtime.rfind('1', 0) == 0) {
    r.model = KernelPreemption::kRealtime;
    r.source = "/sys/kernel/realtime";
    return r;
  }
  // The dynamic model now in force: "none (voluntary) full lazy".
  const std::size_t open = t.debugfs_preempt.find('(');
  const std::size_t close = t.debugfs_preempt.find(')', open);
  if (open != std::string::npos && close != std::string::npos &&
      model_named(t.debugfs_preempt.substr(open + 1, close - open - 1), r.model)) {
    r.source = "/sys/kernel/debug/sched/preempt";
    return r;
  }
  const bool dynamic = has_word(t.uname_version, "PREEMPT_DYNAMIC") ||
                       has_line(t.config, "CONFIG_PREEMPT_DYNAMIC=y");
  if (dynamic) {
    std::istringstream words(t.cmdline);
    std::string w;
    while (words >> w)
      if (w.rfind("preempt=", 0) == 0 && model_named(w.substr(8), r.model)) {
        r.source = "/proc/cmdline " + w;
        return r;
      }
  }
  // The build's choice (a dynamic kernel's default).
  const std::pair<const char*, KernelPreemption> built[] = {
      {"CONFIG_PREEMPT_RT=y", KernelPreemption::kRealtime},
      {"CONFIG_PREEMPT_LAZY=y", KernelPreemption::kLazy},
      {"CONFIG_PREEMPT=y", KernelPreemption::kFull},
      {"CONFIG_PREEMPT_VOLUNTARY=y", KernelPreemption::kVoluntary},
      {"CONFIG_PREEMPT_NONE=y", KernelPreemption::kNone}};
  for (const auto& [line, model] : built)
    if (has_line(t.config, line)) {
      r.model = model;
      r.source = std::string("/proc/config.gz ") + line;
      return r;
    }
  if (has_word(t.uname_version, "PREEMPT_RT")) {
    r.model = KernelPreemption::kRealtime;
    r.source = "uname -v";
  } else if (!dynamic && has_word(t.uname_version, "PREEMPT")) {
    r.model = KernelPreemption::kFull;
    r.source = "uname -v";
  } else if (!t.uname_version.empty()) {
    r.source = dynamic ? "uname -v: PREEMPT_DYNAMIC, the model in force not readable"
                       : "uname -v: none or voluntary";
  }
  return r;
}

KernelPreemptionReport kernel_preemption() {
  KernelPreemptionTexts t;
  t.realtime = read_text("/sys/kernel/realtime");
  t.debugfs_preempt = read_text("/sys/kernel/debug/sched/preempt");
  t.cmdline = read_text("/proc/cmdline");
  t.config = read_gzip_text("/proc/config.gz");
  utsname u{};
  if (uname(&u) == 0) t.uname_version = u.version;
  return classify_kernel_preemption(t);
}

bool RtSetupReport::all_ok() const {
  for (const auto& step : steps) {
    if (!step.ok) {
      return false;
    }
  }
  return true;
}

std::string RtSetupReport::summary() const {
  std::string out;
  for (const auto& step : steps) {
    out += step.ok ? "ok: " : "FAILED: ";
    out += step.message;
    out += '\n';
  }
  return out;
}

RtSetupReport apply_rt_settings(const RtSettings& settings) {
  RtSetupReport report;
  if (settings.policy == RtPolicy::kOff) {
    report.steps.push_back({true, "real-time settings off (policy: off)"});
    return report;
  }
  auto take = [&](RtStepResult result) {
    if (!result.ok && settings.policy == RtPolicy::kEnforce) {
      throw RtSetupError("real-time setup (policy: enforce): " + result.message);
    }
    report.steps.push_back(std::move(result));
  };
  if (settings.lock_memory) {
    take(lock_memory());
  }
  if (settings.cpu >= 0) {
    take(set_cpu_affinity(settings.cpu));
  }
  if (settings.fifo_priority > 0) {
    take(set_fifo_priority(settings.fifo_priority));
  }
  prefault_stack(settings.prefault_stack_bytes);
  return report;
}

}  // namespace rhp::rt
