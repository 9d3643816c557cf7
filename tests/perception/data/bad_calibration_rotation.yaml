calibration:
  intrinsics: {width_px: 640, height_px: 480, fx_px: 700, fy_px: 700, cx_px: 319.5, cy_px: 239.5}
  table_from_camera: [1, 0, 0, 0, 2, 0, 0, 0, -1]
  camera_position_m: [0, 0, 1]
  image_to_table: [1, 0, 0, 0, 1, 0, 0, 0, 1]
