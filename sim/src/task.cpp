#include "rhp/sim/task.h"

#include <algorithm>
#include <cmath>
#include <nlohmann/json.hpp>
#include <stdexcept>

#include "json_fields.h"

namespace rhp::sim {

using json_fields::field;
using json_fields::finite_field;
using json_fields::positive_field;

double ObjectSpec::footprint_radius() const {
  if (shape == ShapeKind::kCylinder) return size_x / 2.0;
  return std::hypot(size_x, size_y) / 2.0;
}

bool ObjectSpec::operator==(const ObjectSpec& o) const {
  return shape == o.shape && size_x == o.size_x && size_y == o.size_y && height == o.height &&
         mass_kg == o.mass_kg && friction == o.friction && x == o.x && y == o.y && yaw == o.yaw;
}

bool Task::operator==(const Task& o) const {
  return seed == o.seed && index == o.index && objects == o.objects && region_x == o.region_x &&
         region_y == o.region_y && region_radius == o.region_radius && gripper_x == o.gripper_x &&
         gripper_y == o.gripper_y && gripper_yaw == o.gripper_yaw;
}

void to_json(nlohmann::json& j, const ObjectSpec& s) {
  j = nlohmann::json{{"shape", to_string(s.shape)},
                     {"size_x", s.size_x},
                     {"size_y", s.size_y},
                     {"height", s.height},
                     {"mass_kg", s.mass_kg},
                     {"friction", s.friction},
                     {"x", s.x},
                     {"y", s.y},
                     {"yaw", s.yaw}};
}

void from_json(const nlohmann::json& j, ObjectSpec& s) {
  constexpr const char* kWhere = "task object";
  const std::string shape = field<std::string>(j, "shape", kWhere);
  if (shape == "box") {
    s.shape = ShapeKind::kBox;
  } else if (shape == "cylinder") {
    s.shape = ShapeKind::kCylinder;
  } else {
    throw std::invalid_argument("task object: shape '" + shape + "' is not box or cylinder");
  }
  s.size_x = positive_field(j, "size_x", kWhere);
  s.size_y = positive_field(j, "size_y", kWhere);
  s.height = positive_field(j, "height", kWhere);
  s.mass_kg = positive_field(j, "mass_kg", kWhere);
  s.friction = positive_field(j, "friction", kWhere);
  s.x = finite_field(j, "x", kWhere);
  s.y = finite_field(j, "y", kWhere);
  s.yaw = finite_field(j, "yaw", kWhere);
}

void to_json(nlohmann::json& j, const Task& t) {
  j = nlohmann::json{
      {"seed", t.seed},
      {"index", t.index},
      {"objects", t.objects},
      {"region", {{"x", t.region_x}, {"y", t.region_y}, {"radius", t.region_radius}}},
      {"gripper", {{"x", t.gripper_x}, {"y", t.gripper_y}, {"yaw", t.gripper_yaw}}}};
}

void from_json(const nlohmann::json& j, Task& t) {
  constexpr const char* kWhere = "task";
  t.seed = field<std::uint64_t>(j, "seed", kWhere);
  t.index = field<int>(j, "index", kWhere);
  const auto objects = field<nlohmann::json>(j, "objects", kWhere);
  if (!objects.is_array() || objects.empty())
    throw std::invalid_argument("task: field 'objects' must be a non-empty array");
  t.objects.clear();
  for (const auto& o : objects) t.objects.push_back(o.get<ObjectSpec>());
  const auto region = field<nlohmann::json>(j, "region", kWhere);
  t.region_x = finite_field(region, "x", "task region");
  t.region_y = finite_field(region, "y", "task region");
  t.region_radius = positive_field(region, "radius", "task region");
  const auto gripper = field<nlohmann::json>(j, "gripper", kWhere);
  t.gripper_x = finite_field(gripper, "x", "task gripper");
  t.gripper_y = finite_field(gripper, "y", "task gripper");
  t.gripper_yaw = finite_field(gripper, "yaw", "task gripper");
}

std::string task_to_json_text(const Task& task) {
  return nlohmann::json(task).dump();
}

Task task_from_json_text(const std::string& text) {
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(text);
  } catch (const nlohmann::json::parse_error& e) {
    throw std::invalid_argument(std::string("task JSON: ") + e.what());
  }
  return j.get<Task>();
}

}  // namespace rhp::sim
