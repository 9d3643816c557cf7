camera:
  intrinsics:
    width_px: 640
    cx_px: 700.0
