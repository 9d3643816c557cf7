#include "rhp/rt/executive_config.h"

#include <algorithm>
#include <cmath>

#include "rhp/rt/rt_setup.h"

namespace rhp::rt {
namespace {

std::int64_t ms_to_ns(double ms) {
  return static_cast<std::int64_t>(std::llround(ms * 1e6));
}

std::string list_text(const std::vector<int>& values) {
  std::string text = "[";
  for (std::size_t i = 0; i < values.size(); ++i)
    text += (i ? ", " : "") + std::to_string(values[i]);
  return text + "]";
}

std::vector<int> read_cpus(const config::Reader& planner, int control_cpu) {
  if (!planner.has("cpus")) throw planner.error("cpus", "missing (a list of CPUs, e.g. [0])");
  const std::vector<double> raw = planner.numbers("cpus", {}, 0.0, 1023.0);
  if (raw.empty()) throw planner.error("cpus", "must list at least one CPU");
  std::vector<int> cpus;
  for (const double value : raw) {
    if (value != std::floor(value))
      throw planner.error("cpus", "value " + std::to_string(value) + " is not a CPU number");
    const int cpu = static_cast<int>(value);
    if (std::find(cpus.begin(), cpus.end(), cpu) != cpus.end())
      throw planner.error("cpus", "CPU " + std::to_string(cpu) + " is listed twice");
    cpus.push_back(cpu);
  }
  if (control_cpu >= 0 && std::find(cpus.begin(), cpus.end(), control_cpu) != cpus.end())
    throw planner.error("cpus", "value " + list_text(cpus) + " includes CPU " +
                                    std::to_string(control_cpu) +
                                    ", the control thread's (arm.rt.cpu): the planner and the "
                                    "executive must run off the real-time core");
  return cpus;
}

}  // namespace

bool ask_ahead_budget_ms_allowed(double ms, double min_budget_ms) noexcept {
  return ms == 0.0 || (ms >= min_budget_ms && ms <= 60000.0);
}

ExecutiveSettings read_executive_settings(const config::Reader& root) {
  ExecutiveSettings out;
  const config::Reader e = root.section("executive");
  e.reject_unknown_keys({"lead_ms", "replan_budget_ms", "ask_ahead_budget_ms", "min_budget_ms",
                         "poll_period_ms", "max_candidates", "table_in_cell"});
  ExecutiveConfig& x = out.executive;
  x.lead_ns = ms_to_ns(e.required_number("lead_ms", 0.0, 10000.0));
  const double replan_ms = e.required_number("replan_budget_ms", 1.0, 60000.0);
  x.replan_budget_ns = ms_to_ns(replan_ms);
  const double min_ms = e.number("min_budget_ms", 20.0, 1.0, 10000.0);
  if (min_ms > replan_ms)
    throw e.error("min_budget_ms", "value " + std::to_string(min_ms) +
                                       " exceeds replan_budget_ms " + std::to_string(replan_ms));
  x.min_budget_ns = ms_to_ns(min_ms);
  const double ask_ahead_ms = e.number("ask_ahead_budget_ms", 0.0, 0.0, 60000.0);
  if (!ask_ahead_budget_ms_allowed(ask_ahead_ms, min_ms))
    throw e.error("ask_ahead_budget_ms", "value " + std::to_string(ask_ahead_ms) +
                                             " is below min_budget_ms " + std::to_string(min_ms) +
                                             " (0: until lead_ms before the action ends)");
  x.ask_ahead_budget_ns = ms_to_ns(ask_ahead_ms);
  x.poll_period_ns = ms_to_ns(e.number("poll_period_ms", 2.0, 0.1, 100.0));
  x.max_candidates = e.integer("max_candidates", 8, 1, 256);
  const config::Reader t = e.optional_section("table_in_cell");
  t.reject_unknown_keys({"x_m", "y_m", "yaw_rad"});
  out.table.table_in_cell = {t.number("x_m", 0.0, -10.0, 10.0), t.number("y_m", 0.0, -10.0, 10.0),
                             t.number("yaw_rad", 0.0, -3.2, 3.2)};

  const RtSettings control = read_rt_settings(root.section("arm").optional_section("rt"));
  const config::Reader p = root.section("planner");
  // heuristic, action_space, rollouts and horizon say what decides; rhpd reads them
  // (app/daemon_config.h). Placement is read here.
  p.reject_unknown_keys(
      {"threads", "torch_threads", "cpus", "heuristic", "action_space", "rollouts", "horizon"});
  out.planner.threads = p.required_integer("threads", 1, 16);
  out.planner.torch_threads = p.integer("torch_threads", 1, 1, 16);
  out.planner.cpus = read_cpus(p, control.cpu);
  x.cpus = out.planner.cpus;
  return out;
}

ExecutiveSettings load_executive_settings(const std::string& path) {
  return read_executive_settings(config::Reader::load_file(path));
}

}  // namespace rhp::rt
