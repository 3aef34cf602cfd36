# One UAV shuttles between two points 4 m apart while a force/torque step acts on it from
# 20 s: the case for the GP (learn the wrench, cancel it). Fly it with --gp off and --gp on.
format_version: 1
name: wrench_step
description: One UAV shuttles 4 m back and forth; a wrench step from 20 s; GP compensation from 45 s.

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
  a: {enu_m: [0, 0, 6], yaw_deg: 0}
  b: {enu_m: [4, 0, 6], yaw_deg: 0}

schedule:
  start_s: 2.0
  hop_time_s: 5.0
  hold_s: 3.0
  end_s: 82.0

vehicles:
  - {sysid: 1, airframe: paper_quad, start: a, route: [b, a], repeat: true}

controller:
  k: 1
  X: 0.3
  a0: 1.0
  lambda: 0.1
  sigma: 2.0
  safety_distance_m: 1.5
  sensing_radius_m: 8.0
  max_neighbours: 1
  attitude_weight: 0.0075
  attitude_axis_weights: [1.0, 0.9, 0.8]
  position_scale_m: 6.0
  gain_K: 80.0
  gain_c: 100.0
  damping_linear_1_s: 2.5
  damping_angular_1_s: 15.0
  theta_floor: 0.05
  camera: {half_angle_deg: 45.0, range_m: 15.0, enabled: false}
  gp: {enabled: true, switch_on_s: 45.0, window_n: 250, sample_hz: 10.0, kernel: se_iso,
       forgetting_factor: 1.0, confidence_delta: 0.95, refit_period_s: 5.0}

disturbances:
  wrenches:
    - {start_s: 20.0, duration_s: null, sysids: all, force_enu_n: [1.5, 1.0, -1.0], torque_frd_nm: [0.01, -0.01, 0.005]}

safety:
  contact_distance_m: 0.5
  ground_tolerance_m: 0.1
