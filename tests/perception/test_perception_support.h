#pragma once
// Scenes and models shared by the perception tests.

#include <string>

#include "rhp/hal/camera/camera_config.h"
#include "rhp/scene/scene.h"

namespace rhp::perception_test {

/// The shipped camera file's `camera:` section.
inline hal::camera::CameraConfig shipped_camera() {
  return hal::camera::load_camera_config(std::string(RHP_CONFIG_DIR) + "/camera.yaml");
}

inline scene::SceneObject make_object(int id, scene::ShapeKind shape, double size_x, double size_y,
                                      double height, double x, double y, double yaw,
                                      bool is_target = false) {
  scene::SceneObject o;
  o.id = id;
  o.shape = shape;
  o.size_x = size_x;
  o.size_y = size_y;
  o.height = height;
  o.x = x;
  o.y = y;
  o.z = height / 2.0;
  o.yaw = yaw;
  o.is_target = is_target;
  return o;
}

/// Three objects: a box target, a small cylinder and a tall box far off the optical axis.
inline scene::SceneState three_object_scene() {
  scene::SceneState s;
  s.objects.push_back(
      make_object(0, scene::ShapeKind::kBox, 0.05, 0.04, 0.05, -0.05, 0.03, 0.4, true));
  s.objects.push_back(
      make_object(1, scene::ShapeKind::kCylinder, 0.04, 0.04, 0.04, 0.12, -0.1, -1.2));
  s.objects.push_back(make_object(2, scene::ShapeKind::kBox, 0.045, 0.06, 0.06, 0.2, 0.19, 2.5));
  return s;
}

}  // namespace rhp::perception_test
