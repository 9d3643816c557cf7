camera:
  rate_hz: 60
  intrinsics: {width_px: 320, height_px: 240, fx_px: 350.0, fy_px: 350.0}
