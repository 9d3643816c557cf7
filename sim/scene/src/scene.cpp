#include "rhp/scene/scene.h"

namespace rhp::scene {

const char* to_string(ShapeKind kind) {
  return kind == ShapeKind::kBox ? "box" : "cylinder";
}

bool same_objects(const SceneState& a, const SceneState& b) noexcept {
  if (a.objects.size() != b.objects.size()) return false;
  for (std::size_t i = 0; i < a.objects.size(); ++i) {
    const SceneObject& p = a.objects[i];
    const SceneObject& q = b.objects[i];
    if (p.id != q.id || p.shape != q.shape || p.size_x != q.size_x || p.size_y != q.size_y ||
        p.height != q.height)
      return false;
  }
  return true;
}

}  // namespace rhp::scene
