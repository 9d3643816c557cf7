#include "rhp/sim/scene_json.h"

#include <nlohmann/json.hpp>
#include <string>

#include "json_fields.h"

namespace rhp::scene {

using sim::json_fields::field;
using sim::json_fields::finite_field;
using sim::json_fields::positive_field;

void to_json(nlohmann::json& j, const SceneState& s) {
  nlohmann::json objects = nlohmann::json::array();
  for (const SceneObject& o : s.objects) {
    objects.push_back({{"id", o.id},
                       {"shape", to_string(o.shape)},
                       {"size_x", o.size_x},
                       {"size_y", o.size_y},
                       {"height", o.height},
                       {"x", o.x},
                       {"y", o.y},
                       {"z", o.z},
                       {"yaw", o.yaw},
                       {"target", o.is_target},
                       {"dropped", o.dropped}});
  }
  j = nlohmann::json{
      {"table", {{"x", s.table_size_x}, {"y", s.table_size_y}}},
      {"region", {{"x", s.region_x}, {"y", s.region_y}, {"radius", s.region_radius}}},
      {"objects", std::move(objects)},
      {"gripper",
       {{"x", s.gripper.x},
        {"y", s.gripper.y},
        {"yaw", s.gripper.yaw},
        {"jaw_gap", s.gripper.jaw_gap},
        {"jaw_closed", s.gripper.jaw_closed},
        {"grasped", s.gripper.grasped}}},
      {"finger", {{"length", s.finger_length}, {"width", s.finger_width}}},
      {"jaw_open_gap", s.jaw_open_gap}};
}

void from_json(const nlohmann::json& j, SceneState& s) {
  const auto table = field<nlohmann::json>(j, "table", "scene");
  s.table_size_x = positive_field(table, "x", "scene table");
  s.table_size_y = positive_field(table, "y", "scene table");
  const auto region = field<nlohmann::json>(j, "region", "scene");
  s.region_x = finite_field(region, "x", "scene region");
  s.region_y = finite_field(region, "y", "scene region");
  s.region_radius = positive_field(region, "radius", "scene region");
  const auto objects = field<nlohmann::json>(j, "objects", "scene");
  if (!objects.is_array()) throw std::invalid_argument("scene: field 'objects' must be an array");
  s.objects.clear();
  for (std::size_t i = 0; i < objects.size(); ++i) {
    const std::string where = "scene object " + std::to_string(i);
    const nlohmann::json& o = objects[i];
    SceneObject out;
    out.id = field<std::int32_t>(o, "id", where.c_str());
    const auto shape = field<std::string>(o, "shape", where.c_str());
    if (shape == "box") {
      out.shape = ShapeKind::kBox;
    } else if (shape == "cylinder") {
      out.shape = ShapeKind::kCylinder;
    } else {
      throw std::invalid_argument(where + ": shape '" + shape + "' is not box or cylinder");
    }
    out.size_x = positive_field(o, "size_x", where.c_str());
    out.size_y = positive_field(o, "size_y", where.c_str());
    out.height = positive_field(o, "height", where.c_str());
    out.x = finite_field(o, "x", where.c_str());
    out.y = finite_field(o, "y", where.c_str());
    out.z = finite_field(o, "z", where.c_str());
    out.yaw = finite_field(o, "yaw", where.c_str());
    out.is_target = field<bool>(o, "target", where.c_str());
    out.dropped = field<bool>(o, "dropped", where.c_str());
    s.objects.push_back(out);
  }
  const auto g = field<nlohmann::json>(j, "gripper", "scene");
  s.gripper.x = finite_field(g, "x", "scene gripper");
  s.gripper.y = finite_field(g, "y", "scene gripper");
  s.gripper.yaw = finite_field(g, "yaw", "scene gripper");
  s.gripper.jaw_gap = finite_field(g, "jaw_gap", "scene gripper");
  s.gripper.jaw_closed = field<bool>(g, "jaw_closed", "scene gripper");
  s.gripper.grasped = field<int>(g, "grasped", "scene gripper");
  if (s.gripper.grasped < -1 || s.gripper.grasped >= static_cast<int>(s.objects.size()))
    throw std::invalid_argument("scene gripper: field 'grasped' is " +
                                std::to_string(s.gripper.grasped) + ", not -1 or an object index");
  const auto finger = field<nlohmann::json>(j, "finger", "scene");
  s.finger_length = positive_field(finger, "length", "scene finger");
  s.finger_width = positive_field(finger, "width", "scene finger");
  s.jaw_open_gap = positive_field(j, "jaw_open_gap", "scene");
}

}  // namespace rhp::scene
