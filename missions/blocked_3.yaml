# Two UAVs swap places head-on while a third hovers on the line between them (it moves
# only half a metre up and back): the swappers must pass a vehicle that does not give way.
# Cameras on (the camera term in the potential).
format_version: 1
name: blocked_3
description: A head-on swap past a third UAV hovering in the path.

origin:                      # PX4 SITL's default home
  lat_deg: 47.397742
  lon_deg: 8.545594
  alt_m: 488.0

airframes:
  paper_quad:
    mass_kg: 1.3
    diagonal_m: 0.45
    inertia_kg_m2: [0.02, 0.02, 0.04]
    max_speed_m_s: 8.0
    max_accel_m_s2: 4.0

points:
  west: {enu_m: [0, 0, 10], yaw_deg: 90}
  east: {enu_m: [20, 0, 10], yaw_deg: 270}
  mid: {enu_m: [10, 0, 10], yaw_deg: 0}
  mid_up: {enu_m: [10, 0, 10.5], yaw_deg: 0}

schedule:
  start_s: 2.0
  hop_time_s: 30.0           # passing a vehicle that does not give way takes longer than a swap (one run took 24 s, another was still 5 m off after 28 s)
  hold_s: 6.0
  end_s: 74.0

vehicles:
  - {sysid: 1, airframe: paper_quad, start: west, route: [{point: east, yaw_deg: 90}, {point: west, yaw_deg: 270}]}
  - {sysid: 2, airframe: paper_quad, start: east, route: [{point: west, yaw_deg: 270}, {point: east, yaw_deg: 90}]}
  - {sysid: 3, airframe: paper_quad, start: mid, route: [{point: mid_up, hop_time_s: 34.0}, {point: mid, hop_time_s: 32.0, hold_s: 0.0}]}

controller:
  k: 1
  X: 0.3
  a0: 1.0
  lambda: 0.1
  sigma: 2.0
  safety_distance_m: 1.5
  sensing_radius_m: 8.0
  max_neighbours: 2
  attitude_weight: 0.0075
  attitude_axis_weights: [1.0, 0.9, 0.8]
  position_scale_m: 6.0
  gain_K: 80.0
  gain_c: 100.0
  damping_linear_1_s: 2.5
  damping_angular_1_s: 15.0
  theta_floor: 0.05
  camera: {half_angle_deg: 45.0, range_m: 15.0, enabled: true}
  gp: {enabled: false, switch_on_s: null, window_n: 250, sample_hz: 10.0, kernel: se_iso,
       forgetting_factor: 1.0, confidence_delta: 0.95, refit_period_s: 5.0}

safety:
  contact_distance_m: 0.5
  ground_tolerance_m: 0.1
