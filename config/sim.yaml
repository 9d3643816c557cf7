# Simulated table task: the embedded defaults, spelled out. Units: m, rad, kg, s.
# Load with `rhp eval --config config/sim.yaml`; every key is optional and range-checked.
world:
  table_size_x: 0.6
  table_size_y: 0.6
  table_thickness: 0.05
  table_friction: 0.5
  gravity: 9.81
  step_s: 0.01               # ODE dWorldStep
  max_linear_speed: 0.15     # gripper speed along an action (m/s)
  max_angular_speed: 1.5     # gripper yaw rate (rad/s)
  settle_min_s: 0.04
  settle_max_s: 0.25
  settle_linear_speed: 0.01  # objects slower than this are at rest (m/s)
  settle_angular_speed: 0.2
  max_contacts: 4            # contact points per geom pair
  contact_erp: 0.3
  contact_cfm: 0.0001
  drop_depth: 0.02
  gripper:
    finger_length: 0.02
    finger_width: 0.012
    finger_height: 0.06
    finger_clearance: 0.003
    jaw_open_gap: 0.11
    jaw_closed_gap: 0.004
    jaw_speed: 0.25
    grasp_lift: 0.004
    workspace_margin: 0.08
task:
  min_clutter: 0
  max_clutter: 4
  box_side_min: 0.03
  box_side_max: 0.06
  cylinder_diameter_min: 0.03
  cylinder_diameter_max: 0.06
  height_min: 0.04
  height_max: 0.06
  mass_min_kg: 0.05
  mass_max_kg: 0.3
  friction_min: 0.3
  friction_max: 0.7
  cylinder_probability: 0.4
  edge_margin: 0.07
  min_clearance: 0.015
  region_radius: 0.06
  min_target_region_distance: 0.15
  gripper_clearance: 0.03
reward:
  success: 1.0
  drop: -1.0
  per_action: -0.01
  discount: 0.95
  max_actions: 35
actions:
  discrete_step: 0.05
  discrete_turn: 0.3926990817          # 22.5 degrees
  continuous_max_translation: 0.15
  continuous_max_rotation: 0.7853981634  # 45 degrees
