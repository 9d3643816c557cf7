#include "rhp/sim/action.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>

namespace rhp::sim {

const char* to_string(ActionSpaceKind kind) {
  return kind == ActionSpaceKind::kDiscrete ? "discrete" : "continuous";
}

ActionSpaceKind parse_action_space_kind(const std::string& text) {
  if (text == "discrete") return ActionSpaceKind::kDiscrete;
  if (text == "continuous") return ActionSpaceKind::kContinuous;
  throw std::invalid_argument("action space '" + text + "' is not one of: discrete, continuous");
}

namespace {

/// Fixed primitives: 8 translations of `step` in the gripper frame (forward, back, left, right and
/// the diagonals), the same 8 of `long_step` if it is set (> 0: travel in few steps, line up with
/// the short ones), two turns, open, close.
class DiscreteActionSpace final : public ActionSpace {
 public:
  explicit DiscreteActionSpace(const ActionSpaceConfig& config) {
    const double t = config.discrete_turn;
    auto add_translations = [&](double d, const std::string& suffix) {
      const double r = d / std::sqrt(2.0);
      const std::vector<Primitive> eight = {
          {{d, 0, 0, JawCommand::kKeep}, "forward" + suffix},
          {{-d, 0, 0, JawCommand::kKeep}, "back" + suffix},
          {{0, d, 0, JawCommand::kKeep}, "left" + suffix},
          {{0, -d, 0, JawCommand::kKeep}, "right" + suffix},
          {{r, r, 0, JawCommand::kKeep}, "forward-left" + suffix},
          {{r, -r, 0, JawCommand::kKeep}, "forward-right" + suffix},
          {{-r, r, 0, JawCommand::kKeep}, "back-left" + suffix},
          {{-r, -r, 0, JawCommand::kKeep}, "back-right" + suffix},
      };
      primitives_.insert(primitives_.end(), eight.begin(), eight.end());
    };
    add_translations(config.discrete_step, "");
    if (config.discrete_long_step > 0.0) add_translations(config.discrete_long_step, "-long");
    primitives_.push_back({{0, 0, t, JawCommand::kKeep}, "turn-left"});
    primitives_.push_back({{0, 0, -t, JawCommand::kKeep}, "turn-right"});
    primitives_.push_back({{0, 0, 0, JawCommand::kOpen}, "open"});
    primitives_.push_back({{0, 0, 0, JawCommand::kClose}, "close"});
    const double d = std::max(config.discrete_step, config.discrete_long_step);
    lower_ = {-d, -d, -t, -1.0};
    upper_ = {d, d, t, 1.0};
  }
  ActionSpaceKind kind() const override { return ActionSpaceKind::kDiscrete; }
  int primitive_count() const override { return static_cast<int>(primitives_.size()); }
  Action primitive(int index) const override { return at(index).action; }
  std::string primitive_name(int index) const override { return at(index).name; }
  Action from_vector(const ContinuousVector&, bool*) const override {
    throw std::logic_error("discrete action space: actions are primitives, not vectors");
  }
  ContinuousVector lower_bound() const override { return lower_; }
  ContinuousVector upper_bound() const override { return upper_; }
  bool clip(Action& action) const override {
    int best = 0;
    double best_distance = std::numeric_limits<double>::infinity();
    for (int i = 0; i < primitive_count(); ++i) {
      const Action& p = primitives_[static_cast<std::size_t>(i)].action;
      if (p == action) return false;
      double dist = std::hypot(p.dx - action.dx, p.dy - action.dy, 0.1 * (p.dyaw - action.dyaw));
      if (p.jaw != action.jaw) dist += 1.0;
      if (dist < best_distance) {
        best_distance = dist;
        best = i;
      }
    }
    action = primitives_[static_cast<std::size_t>(best)].action;
    return true;
  }

 private:
  struct Primitive {
    Action action;
    std::string name;
  };
  const Primitive& at(int index) const {
    if (index < 0 || index >= primitive_count())
      throw std::out_of_range("discrete action index " + std::to_string(index) +
                              " is outside [0, " + std::to_string(primitive_count() - 1) + "]");
    return primitives_[static_cast<std::size_t>(index)];
  }
  std::vector<Primitive> primitives_;
  ContinuousVector lower_{};
  ContinuousVector upper_{};
};

/// Bounded vector (dx, dy, dyaw, jaw) with |dx|,|dy| <= max_translation, |dyaw| <= max_rotation.
class ContinuousActionSpace final : public ActionSpace {
 public:
  explicit ContinuousActionSpace(const ActionSpaceConfig& config) {
    const double m = config.continuous_max_translation;
    const double r = config.continuous_max_rotation;
    lower_ = {-m, -m, -r, -1.0};
    upper_ = {m, m, r, 1.0};
  }
  ActionSpaceKind kind() const override { return ActionSpaceKind::kContinuous; }
  int primitive_count() const override { return 0; }
  Action primitive(int index) const override {
    throw std::out_of_range("continuous action space has no primitive " + std::to_string(index));
  }
  std::string primitive_name(int index) const override {
    throw std::out_of_range("continuous action space has no primitive " + std::to_string(index));
  }
  Action from_vector(const ContinuousVector& raw, bool* clipped) const override {
    ContinuousVector v = raw;
    bool any = false;
    for (std::size_t i = 0; i < v.size(); ++i) {
      if (!std::isfinite(v[i])) {
        v[i] = 0.0;
        any = true;
      }
      const double c = std::clamp(v[i], lower_[i], upper_[i]);
      if (c != v[i]) any = true;
      v[i] = c;
    }
    if (clipped != nullptr) *clipped = any;
    Action a{v[0], v[1], v[2], JawCommand::kKeep};
    if (v[3] >= kJawDeadband) a.jaw = JawCommand::kClose;
    if (v[3] <= -kJawDeadband) a.jaw = JawCommand::kOpen;
    return a;
  }
  ContinuousVector lower_bound() const override { return lower_; }
  ContinuousVector upper_bound() const override { return upper_; }
  bool clip(Action& action) const override {
    const double jaw = action.jaw == JawCommand::kClose  ? 1.0
                       : action.jaw == JawCommand::kOpen ? -1.0
                                                         : 0.0;
    bool clipped = false;
    action = from_vector({action.dx, action.dy, action.dyaw, jaw}, &clipped);
    return clipped;
  }

 private:
  ContinuousVector lower_{};
  ContinuousVector upper_{};
};

}  // namespace

std::unique_ptr<ActionSpace> make_action_space(ActionSpaceKind kind,
                                               const ActionSpaceConfig& config) {
  if (kind == ActionSpaceKind::kDiscrete) return std::make_unique<DiscreteActionSpace>(config);
  return std::make_unique<ContinuousActionSpace>(config);
}

}  // namespace rhp::sim
