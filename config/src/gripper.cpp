#include "rhp/config/gripper.h"

#include <sstream>

namespace rhp::config {

bool GripperSpec::operator==(const GripperSpec& o) const {
  return jaw_open_m == o.jaw_open_m && jaw_closed_m == o.jaw_closed_m &&
         jaw_speed_mps == o.jaw_speed_mps && finger_length_m == o.finger_length_m &&
         finger_width_m == o.finger_width_m && finger_height_m == o.finger_height_m &&
         grip_force_n == o.grip_force_n && push_force_n == o.push_force_n &&
         push_torque_nm == o.push_torque_nm;
}

GripperSpec read_gripper_spec(const Reader& r) {
  r.reject_unknown_keys({"jaw_open_m", "jaw_closed_m", "jaw_speed_mps", "finger_length_m",
                         "finger_width_m", "finger_height_m", "grip_force_n", "push_force_n",
                         "push_torque_nm"});
  GripperSpec g;
  g.jaw_open_m = r.required_number("jaw_open_m", 0.01, 0.3);
  g.jaw_closed_m = r.required_number("jaw_closed_m", 0.0, 0.05);
  g.jaw_speed_mps = r.required_number("jaw_speed_mps", 0.005, 2.0);
  g.finger_length_m = r.required_number("finger_length_m", 0.005, 0.1);
  g.finger_width_m = r.required_number("finger_width_m", 0.002, 0.05);
  g.finger_height_m = r.required_number("finger_height_m", 0.01, 0.2);
  g.grip_force_n = r.required_number("grip_force_n", 0.1, 200.0);
  g.push_force_n = r.required_number("push_force_n", 0.1, 500.0);
  g.push_torque_nm = r.required_number("push_torque_nm", 0.01, 50.0);
  if (!(g.jaw_closed_m < g.jaw_open_m)) {
    std::ostringstream what;
    what << "value " << g.jaw_closed_m << " must be smaller than jaw_open_m (" << g.jaw_open_m
         << ")";
    throw r.error("jaw_closed_m", what.str());
  }
  return g;
}

GripperSpec load_gripper_spec(const std::string& cell_path) {
  return read_gripper_spec(Reader::load_file(cell_path).section("gripper"));
}

}  // namespace rhp::config
