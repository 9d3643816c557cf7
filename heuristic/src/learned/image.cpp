#include "rhp/heuristic/learned/image.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace rhp::heuristic {

const char* to_string(ImageChannel channel) {
  switch (channel) {
    case ImageChannel::kTable:
      return "table";
    case ImageChannel::kRegion:
      return "region";
    case ImageChannel::kTarget:
      return "target";
    case ImageChannel::kClutter:
      return "clutter";
    case ImageChannel::kGripper:
      return "gripper";
  }
  return "?";
}

ImageChannel parse_image_channel(const std::string& text) {
  for (ImageChannel c : {ImageChannel::kTable, ImageChannel::kRegion, ImageChannel::kTarget,
                         ImageChannel::kClutter, ImageChannel::kGripper}) {
    if (text == to_string(c)) return c;
  }
  throw std::invalid_argument("image channel '" + text +
                              "' is not one of: table, region, target, clutter, gripper");
}

const char* to_string(ImageFrame frame) {
  return frame == ImageFrame::kTable ? "table" : "target";
}

ImageFrame parse_image_frame(const std::string& text) {
  if (text == "table") return ImageFrame::kTable;
  if (text == "target") return ImageFrame::kTarget;
  throw std::invalid_argument("image frame '" + text + "' is not one of: table, target");
}

bool ImageSpec::operator==(const ImageSpec& other) const {
  return size_px == other.size_px && view_size_m == other.view_size_m && frame == other.frame &&
         supersampling == other.supersampling && channels == other.channels;
}

void validate(const ImageSpec& spec) {
  if (spec.size_px < 4 || spec.size_px > 512)
    throw std::invalid_argument("image spec: size_px " + std::to_string(spec.size_px) +
                                " is outside [4, 512]");
  if (!(spec.view_size_m > 0.0) || !std::isfinite(spec.view_size_m))
    throw std::invalid_argument("image spec: view_size_m must be a positive length");
  if (spec.supersampling < 1 || spec.supersampling > 16)
    throw std::invalid_argument("image spec: supersampling " + std::to_string(spec.supersampling) +
                                " is outside [1, 16]");
  if (spec.channels.empty()) throw std::invalid_argument("image spec: no channels");
  for (std::size_t i = 0; i < spec.channels.size(); ++i) {
    for (std::size_t j = i + 1; j < spec.channels.size(); ++j) {
      if (spec.channels[i] == spec.channels[j])
        throw std::invalid_argument(std::string("image spec: channel '") +
                                    to_string(spec.channels[i]) + "' appears twice");
    }
  }
}

ViewCentre view_centre(const sim::SceneState& state, const ImageSpec& spec) {
  if (spec.frame == ImageFrame::kTarget && !state.objects.empty())
    return {state.target().x, state.target().y};
  return {};
}

namespace {

/// A convex footprint in the plane: the x-interval it covers on a horizontal line, and the
/// y-range outside which it covers nothing.
struct Footprint {
  enum class Kind { kRectangle, kDisc } kind = Kind::kRectangle;
  double cx = 0.0;
  double cy = 0.0;
  double cos_yaw = 1.0;
  double sin_yaw = 0.0;
  double half_x = 0.0;  ///< rectangle half sides along its local axes; disc: radius in half_x
  double half_y = 0.0;

  static Footprint rectangle(double cx, double cy, double yaw, double size_x, double size_y) {
    Footprint f;
    f.cx = cx;
    f.cy = cy;
    f.cos_yaw = std::cos(yaw);
    f.sin_yaw = std::sin(yaw);
    f.half_x = size_x / 2.0;
    f.half_y = size_y / 2.0;
    return f;
  }
  static Footprint disc(double cx, double cy, double radius) {
    Footprint f;
    f.kind = Kind::kDisc;
    f.cx = cx;
    f.cy = cy;
    f.half_x = radius;
    return f;
  }

  [[nodiscard]] double y_extent() const {
    if (kind == Kind::kDisc) return half_x;
    return std::abs(sin_yaw) * half_x + std::abs(cos_yaw) * half_y;
  }

  /// Closed interval [lo, hi] of x covered on the line y; false if the line misses the shape.
  bool interval(double y, double& lo, double& hi) const {
    const double dy = y - cy;
    if (kind == Kind::kDisc) {
      const double r2 = half_x * half_x - dy * dy;
      if (r2 < 0.0) return false;
      const double w = std::sqrt(r2);
      lo = cx - w;
      hi = cx + w;
      return true;
    }
    // Local coordinates of (cx + t, y): u = c t + s dy, v = -s t + c dy; inside iff |u| <= half_x
    // and |v| <= half_y. Each bound is linear in t: intersect the two slabs.
    double t_lo = -INFINITY;
    double t_hi = INFINITY;
    auto slab = [&](double slope, double offset, double half) {
      if (slope == 0.0) return std::abs(offset) <= half;
      double a = (-half - offset) / slope;
      double b = (half - offset) / slope;
      if (a > b) std::swap(a, b);
      t_lo = std::max(t_lo, a);
      t_hi = std::min(t_hi, b);
      return t_lo <= t_hi;
    };
    if (!slab(cos_yaw, sin_yaw * dy, half_x)) return false;
    if (!slab(-sin_yaw, cos_yaw * dy, half_y)) return false;
    lo = cx + t_lo;
    hi = cx + t_hi;
    return true;
  }
};

/// Adds a footprint's supersample counts to one channel plane (size x size floats).
class PlaneRasteriser {
 public:
  PlaneRasteriser(const ImageSpec& spec, ViewCentre centre)
      : size_(spec.size_px),
        n_(spec.supersampling),
        samples_(spec.size_px * spec.supersampling),
        step_(spec.resolution_m_per_px() / spec.supersampling),
        x0_(centre.x - spec.view_size_m / 2.0),
        y1_(centre.y + spec.view_size_m / 2.0) {}

  void add(const Footprint& f, float* plane) const {
    const double extent = f.y_extent();
    // Sample row i has its centre at y1 - (i + 0.5) step; sample column j at x0 + (j + 0.5) step.
    const int i_first =
        std::max(0, static_cast<int>(std::ceil((y1_ - (f.cy + extent)) / step_ - 0.5)));
    const int i_last =
        std::min(samples_ - 1, static_cast<int>(std::floor((y1_ - (f.cy - extent)) / step_ - 0.5)));
    for (int i = i_first; i <= i_last; ++i) {
      double lo = 0.0;
      double hi = 0.0;
      if (!f.interval(y1_ - (i + 0.5) * step_, lo, hi)) continue;
      const double j_lo = std::ceil((lo - x0_) / step_ - 0.5);
      const double j_hi = std::floor((hi - x0_) / step_ - 0.5);
      if (j_hi < 0.0 || j_lo > samples_ - 1) continue;
      const int j_first = std::max(0, static_cast<int>(j_lo));
      const int j_last = std::min(samples_ - 1, static_cast<int>(j_hi));
      if (j_first > j_last) continue;
      float* row = plane + static_cast<std::size_t>(i / n_) * static_cast<std::size_t>(size_);
      for (int c = j_first / n_; c <= j_last / n_; ++c) {
        const int covered = std::min(j_last, c * n_ + n_ - 1) - std::max(j_first, c * n_) + 1;
        row[c] += static_cast<float>(covered);
      }
    }
  }

 private:
  int size_;
  int n_;
  int samples_;
  double step_;
  double x0_;
  double y1_;
};

void add_fingers(const sim::SceneState& state, const PlaneRasteriser& raster, float* plane) {
  const sim::GripperState& g = state.gripper;
  const double offset = g.jaw_gap / 2.0 + state.finger_width / 2.0;
  const double c = std::cos(g.yaw);
  const double s = std::sin(g.yaw);
  for (double side : {1.0, -1.0}) {
    raster.add(Footprint::rectangle(g.x - s * side * offset, g.y + c * side * offset, g.yaw,
                                    state.finger_length, state.finger_width),
               plane);
  }
}

Footprint object_footprint(const sim::SceneObject& o) {
  if (o.shape == sim::ShapeKind::kCylinder) return Footprint::disc(o.x, o.y, o.size_x / 2.0);
  return Footprint::rectangle(o.x, o.y, o.yaw, o.size_x, o.size_y);
}

}  // namespace

void render_image(const sim::SceneState& state, const ImageSpec& spec, float* out) {
  const PlaneRasteriser raster(spec, view_centre(state, spec));
  const std::size_t plane_size =
      static_cast<std::size_t>(spec.size_px) * static_cast<std::size_t>(spec.size_px);
  std::fill(out, out + plane_size * spec.channels.size(), 0.0f);
  for (std::size_t k = 0; k < spec.channels.size(); ++k) {
    float* plane = out + k * plane_size;
    switch (spec.channels[k]) {
      case ImageChannel::kTable:
        raster.add(Footprint::rectangle(0.0, 0.0, 0.0, state.table_size_x, state.table_size_y),
                   plane);
        break;
      case ImageChannel::kRegion:
        raster.add(Footprint::disc(state.region_x, state.region_y, state.region_radius), plane);
        break;
      case ImageChannel::kTarget:
      case ImageChannel::kClutter: {
        const bool want_target = spec.channels[k] == ImageChannel::kTarget;
        for (const sim::SceneObject& o : state.objects) {
          if (o.dropped || o.is_target != want_target) continue;
          raster.add(object_footprint(o), plane);
        }
        break;
      }
      case ImageChannel::kGripper:
        add_fingers(state, raster, plane);
        break;
    }
    // Counts to area shares; a sum above one full pixel is the union of touching shapes.
    const float full = static_cast<float>(spec.supersampling * spec.supersampling);
    const float inverse = 1.0f / full;
    for (std::size_t p = 0; p < plane_size; ++p) plane[p] = std::min(plane[p], full) * inverse;
  }
}

std::vector<float> render_image(const sim::SceneState& state, const ImageSpec& spec) {
  std::vector<float> out(static_cast<std::size_t>(spec.element_count()));
  render_image(state, spec, out.data());
  return out;
}

const std::vector<std::string>& state_feature_names() {
  static const std::vector<std::string> names = {
      "gripper_x",      "gripper_y",   "gripper_cos_yaw", "gripper_sin_yaw",
      "jaw_gap",        "jaw_closed",  "holding_target",  "holding_other",
      "target_forward", "target_left", "region_forward",  "region_left"};
  return names;
}

int state_feature_count() {
  return static_cast<int>(state_feature_names().size());
}

void state_features(const sim::SceneState& state, const ImageSpec& spec, float* out) {
  const ViewCentre centre = view_centre(state, spec);
  const double scale = 2.0 / spec.view_size_m;
  const sim::GripperState& g = state.gripper;
  const double c = std::cos(g.yaw);
  const double s = std::sin(g.yaw);
  // World offset from the gripper to the gripper frame (forward, left), scaled.
  auto forward = [&](double x, double y) { return (c * (x - g.x) + s * (y - g.y)) * scale; };
  auto left = [&](double x, double y) { return (-s * (x - g.x) + c * (y - g.y)) * scale; };
  const bool has_target = !state.objects.empty();
  const double target_x = has_target ? state.target().x : g.x;
  const double target_y = has_target ? state.target().y : g.y;
  const bool holding = g.grasped >= 0 && g.grasped < static_cast<int>(state.objects.size());
  const bool holding_target =
      holding && state.objects[static_cast<std::size_t>(g.grasped)].is_target;
  const double values[] = {(g.x - centre.x) * scale,
                           (g.y - centre.y) * scale,
                           c,
                           s,
                           state.jaw_open_gap > 0.0 ? g.jaw_gap / state.jaw_open_gap : 0.0,
                           g.jaw_closed ? 1.0 : 0.0,
                           holding_target ? 1.0 : 0.0,
                           holding && !holding_target ? 1.0 : 0.0,
                           forward(target_x, target_y),
                           left(target_x, target_y),
                           forward(state.region_x, state.region_y),
                           left(state.region_x, state.region_y)};
  static_assert(sizeof(values) / sizeof(values[0]) == 12, "one value per feature name");
  for (std::size_t i = 0; i < sizeof(values) / sizeof(values[0]); ++i)
    out[i] = static_cast<float>(values[i]);
}

}  // namespace rhp::heuristic
