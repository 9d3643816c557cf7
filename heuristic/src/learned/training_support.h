#pragma once
// Helpers the training stages share (imitation.cpp, ppo.cpp); private to heuristic_learned.

#include <chrono>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include "rhp/heuristic/learned/model_info.h"
#include "rhp/sim/task_generator.h"

namespace rhp::heuristic::training {

/// Monotonic seconds, for wall times of epochs, iterations and phases.
inline double now_s() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

/// A hyper-parameter as recorded in a model's metadata: 6 significant digits.
inline std::string number_text(double v) {
  std::ostringstream out;
  out.precision(6);
  out << v;
  return out.str();
}

/// Fisher-Yates with sim::Rng: the same order on every platform for a seed.
template <typename T>
void shuffle(std::vector<T>& items, sim::Rng& rng) {
  for (std::size_t i = items.size(); i > 1; --i) {
    const auto j = static_cast<std::size_t>(rng.uniform_int(0, static_cast<int>(i) - 1));
    std::swap(items[i - 1], items[j]);
  }
}

/// Writes a checkpoint's text through `path + ".part"` renamed into place, so that a reader never
/// sees half a file. Throws ModelFileError naming the checkpoint.
inline void write_text_atomically(const std::string& path, const std::string& text) {
  const std::string temporary = path + ".part";
  {
    std::ofstream out(temporary, std::ios::trunc);
    out << text;
    if (!out) throw ModelFileError("checkpoint '" + path + "': cannot write '" + temporary + "'");
  }
  std::filesystem::rename(temporary, path);
}

}  // namespace rhp::heuristic::training
