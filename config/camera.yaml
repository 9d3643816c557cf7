# The cell's camera (rhp/hal/camera/camera_config.h has the schema and ranges): a fixed
# perspective camera above the table looking down, the ArUco markers on the table's corners, and
# what the virtual camera adds to its images. Read by the virtual camera, perception and
# `rhp calibrate`. Table frame: origin at the table top's centre, z up; metres, radians, pixels.
camera:
  intrinsics:
    width_px: 640
    height_px: 480
    fx_px: 700.0
    fy_px: 700.0
    cx_px: 319.5
    cy_px: 239.5
  mount:                     # optical centre in the table frame; tilt from straight down
    x_m: 0.005
    y_m: -0.01
    z_m: 1.0
    roll_rad: 0.012
    pitch_rad: -0.008
    yaw_rad: 0.01
  rate_hz: 30
  effects:                   # virtual camera only
    noise_sigma: 2.0         # grey levels (0..255)
    blur_sigma_px: 0.7
    light_min: 0.75          # lighting gradient across the image
    light_max: 1.05
    light_direction_rad: 0.6
  table_markers:
    dictionary: 4x4_50
    corner_ids: [46, 47, 48, 49]   # corners (-x,-y), (+x,-y), (+x,+y), (-x,+y)
    marker_size_m: 0.04
    inset_m: 0.025           # table edge to marker centre
    table_size_x_m: 0.6
    table_size_y_m: 0.6
  # Object marker side / largest square on the top face (box: shorter side; cylinder:
  # diameter / sqrt 2). Cylinders more: their inscribed square is small, and the marker's cells,
  # not its margin, limit detection (its corners then almost touch the rim).
  box_marker_fraction: 0.9
  cylinder_marker_fraction: 0.95

# Marker perception (rhp/hal/perception/marker_perception.h): what it refuses to pass on.
perception:
  max_speed_mps: 0.5               # faster jumps between accepted sightings are misdetections
  position_noise_m: 0.005          # allowed on top of max_speed_mps * dt
  off_table_margin_m: 0.0          # object centres beyond the table edges by more are refused
  max_table_reprojection_px: 2.0   # corner markers further from the calibration: camera moved
  min_confidence: 0.5              # marker squareness at the registered height (0..1)
