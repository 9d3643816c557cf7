# Simulated table task: the embedded defaults, spelled out. Units: m, rad, kg, s.
# Load with `rhp eval --config config/sim.yaml`; every key is optional and range-checked.
world:
  table_size_x: 0.6
  table_size_y: 0.6
  table_thickness: 0.05
  table_friction: 0.5
  gravity: 9.81
  step_s: 0.02               # ODE dWorldStep (s): 3 mm of tool travel at full speed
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
  gripper:                   # the jaw, fingers and force limits: config/cell.yaml `gripper:`
    finger_clearance: 0.003  # finger bottoms above the table top
    workspace_margin: 0.08   # the tool may move this far beyond the table edges
    palm_mass_kg: 0.5        # the moving tool's mass
    finger_mass_kg: 0.05
task:
  # Distribution of tasks: `hard` (clutter on the target's way and around it, regions near edges,
  # push-only targets) or `sparse` (the first generator's uniform clutter, task-for-task as before).
  # The profile selects the defaults below; any key given here then overrides them.
  profile: hard
  min_clutter: 2             # clutter objects besides the target (0..4); rhp eval --objects N forces N-1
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
  edge_margin: 0.07          # target, region and gripper centres this far from the edges (sparse: every object)
  min_clearance: 0.01        # FCL gap between any two objects (sparse default 0.015)
  region_radius: 0.05              # sparse default 0.06
  min_target_region_distance: 0.25  # sparse default 0.15
  gripper_clearance: 0.03
  # Hard profile only (the sparse profile ignores them).
  clutter_edge_margin: 0.035       # clutter footprints this far from the edges
  blocker_min_fraction: 0.3        # the blocker lies between these fractions of the target-to-region way,
  blocker_max_fraction: 0.7
  blocker_lateral_fraction: 0.8    # off the way by at most this share of both inscribed half-widths
  way_clutter_min_fraction: 0.15   # clutter beyond blocker, surrounders and edge object: also on the way
  way_clutter_max_fraction: 0.85
  gripper_start_max_distance: 0.25  # the gripper starts this close to the target (centres, m)
  obstacle_mass_min_kg: 0.5        # blocker and surrounders are heavy: shoving them takes much of the tool's force
  obstacle_mass_max_kg: 1.4
  edge_heading_max_angle: 0.7853981634  # edge tasks: the way heads for the edge within 45 degrees
  min_surrounders: 2               # objects 1-2.5 cm (FCL gap) from the target
  max_surrounders: 2
  surrounder_gap_min: 0.01
  surrounder_gap_max: 0.025
  min_jaw_blocked_fraction: 0.5    # graspable targets: share of open-jaw approach directions blocked
  edge_region_probability: 0.5     # region centre 8-13 cm from one edge, else farther from all edges
  region_edge_distance_min: 0.08
  region_edge_distance_max: 0.13
  push_only_probability: 0.33      # target wider than the open jaw (world.gripper.jaw_open_gap) + margin
  push_only_margin: 0.01
  push_only_max_width: 0.12
  grasp_margin: 0.01               # other targets: narrowest width <= jaw_open_gap - grasp_margin
reward:
  success: 1.0
  drop: -1.0
  per_action: -0.01
  discount: 0.95
  max_actions: 35
actions:
  discrete_step: 0.03              # short translation primitives: line up
  discrete_long_step: 0.1          # long ones, the same 8 directions: travel (0: none)
  discrete_turn: 0.3926990817          # 22.5 degrees
  continuous_max_translation: 0.15
  continuous_max_rotation: 0.7853981634  # 45 degrees
execution:
  mode: perturbed            # perturbed: the executed world differs from the planner's model; exact
  mass_spread: 0.3           # executed mass = nominal x U(0.7, 1.3)
  friction_spread: 0.3       # executed friction = nominal x U(0.7, 1.3)
  position_noise_m: 0.003    # observed planar position noise (std, per axis)
  yaw_noise_rad: 0.05        # observed yaw noise (std)
