#pragma once
// The learned heuristic's input (torch-free): the abstract image of a scene state and a small
// vector of state features.
//
// The abstract image is a top-down view as a stack of class planes, one channel per class (table,
// target region, target, clutter, gripper fingers): float32, channel-major (C x rows x columns),
// each pixel holding the share of the pixel's area the class covers, in [0, 1]. Shares are
// measured by supersampling (`supersampling`^2 sample points per pixel, at the centres of an even
// sub-grid), so a pixel fully inside a shape is exactly 1, fully outside exactly 0, and an edge
// through the middle of a pixel gives 0.5. Sub-pixel positions survive in the grey levels: at the
// default 12.5 mm/px a 3 cm object spans only 2-3 pixels, and grasp tolerances are millimetres.
// Shapes of one channel are summed and clipped at 1 (objects do not interpenetrate, so this is
// their union). Dropped objects are not drawn.
//
// Frame. kTable (the default): the view is centred on the table centre, axes along the table's
// (x right = columns increasing, y up = rows decreasing). The paper's abstract images show the
// whole table with its edges, and the edges are what makes an action dangerous here (an object
// that leaves the table is dropped): a table-centred view keeps every edge in view at a fixed
// place, and the table plane is the same in every image. kTarget centres the view on the target
// (axes still along the table's), trading a fixed table for translation invariance around the
// object that matters; the table plane then shows where the edges are. Both are in the model's
// metadata, so a model is never fed images of another frame.
//
// Pixel (row r, column c) covers world x in [x0 + c res, x0 + (c + 1) res) and
// y in (y1 - (r + 1) res, y1 - r res], with res = view_size_m / size_px (m/px), x0 = centre_x -
// view_size_m / 2 and y1 = centre_y + view_size_m / 2.
//
// State features (state_feature_names()): what the image leaves ambiguous or coarse. The two
// fingers look the same after a half turn, so the gripper's heading, and with it the frame of
// every action (actions are in the gripper's frame), is not in the image: the features carry it,
// the jaw's state, what is held, and the target and region centres in the gripper's frame.

#include <string>
#include <vector>

#include "rhp/sim/types.h"

namespace rhp::heuristic {

enum class ImageChannel { kTable, kRegion, kTarget, kClutter, kGripper };
const char* to_string(ImageChannel channel);
/// "table", "region", "target", "clutter", "gripper"; throws std::invalid_argument otherwise.
ImageChannel parse_image_channel(const std::string& text);

enum class ImageFrame { kTable, kTarget };
const char* to_string(ImageFrame frame);
/// "table" or "target"; throws std::invalid_argument otherwise.
ImageFrame parse_image_frame(const std::string& text);

/// What the network sees: part of a model's metadata, compared field by field on load.
struct ImageSpec {
  int size_px = 64;          ///< square image side (pixels)
  double view_size_m = 0.8;  ///< side of the square area shown (m): the 0.6 m table and a margin
  ImageFrame frame = ImageFrame::kTable;
  int supersampling = 4;  ///< sample points per pixel side (area shares in steps of 1/n^2)
  std::vector<ImageChannel> channels = {ImageChannel::kTable, ImageChannel::kRegion,
                                        ImageChannel::kTarget, ImageChannel::kClutter,
                                        ImageChannel::kGripper};

  [[nodiscard]] double resolution_m_per_px() const { return view_size_m / size_px; }
  [[nodiscard]] int channel_count() const { return static_cast<int>(channels.size()); }
  /// Floats in one image: channels x size_px x size_px.
  [[nodiscard]] int element_count() const { return channel_count() * size_px * size_px; }
  bool operator==(const ImageSpec& other) const;
};

/// Throws std::invalid_argument naming the field if the spec is unusable (size 4..512 px, view
/// > 0, supersampling 1..16, at least one channel, no channel twice).
void validate(const ImageSpec& spec);

/// World coordinates of the view's centre for `state` (the table centre or the target).
struct ViewCentre {
  double x = 0.0;
  double y = 0.0;
};
ViewCentre view_centre(const sim::SceneState& state, const ImageSpec& spec);

/// Renders `state` into `out`, spec.element_count() floats, channel-major; overwrites all of them.
/// Deterministic: the same state and spec give the same bits on every run and thread.
void render_image(const sim::SceneState& state, const ImageSpec& spec, float* out);
std::vector<float> render_image(const sim::SceneState& state, const ImageSpec& spec);

/// Names of the state features, in order: their units and scales are documented at
/// state_features(). A model stores these names; a model with other names is refused.
const std::vector<std::string>& state_feature_names();
int state_feature_count();

/// Writes state_feature_count() floats to `out`:
///   gripper_x, gripper_y        gripper position relative to the view centre / (view_size_m / 2)
///   gripper_cos_yaw, gripper_sin_yaw
///   jaw_gap                     inner finger gap / the open jaw's gap
///   jaw_closed, holding_target, holding_other   0 or 1
///   target_forward, target_left target centre in the gripper frame / (view_size_m / 2)
///   region_forward, region_left region centre in the gripper frame / (view_size_m / 2)
/// The gripper frame is the actions' frame: forward along the approach axis, left = +90 degrees.
void state_features(const sim::SceneState& state, const ImageSpec& spec, float* out);

}  // namespace rhp::heuristic
