#include "rhp/scene/action.h"

#include <sstream>

namespace rhp::scene {

const char* to_string(JawCommand jaw) noexcept {
  switch (jaw) {
    case JawCommand::kKeep:
      return "keep";
    case JawCommand::kOpen:
      return "open";
    case JawCommand::kClose:
      return "close";
  }
  return "?";
}

std::string to_string(const ToolAction& a) {
  std::ostringstream out;
  out.precision(3);
  out << "move(dx=" << a.dx << " dy=" << a.dy << " dyaw=" << a.dyaw << ")";
  if (a.jaw == JawCommand::kOpen) out << "+open";
  if (a.jaw == JawCommand::kClose) out << "+close";
  return out.str();
}

CellAction to_cell_action(const PlanarPose& tool_in_cell, const ToolAction& action) noexcept {
  return {compose(tool_in_cell, PlanarPose{action.dx, action.dy, action.dyaw}), action.jaw};
}

}  // namespace rhp::scene
