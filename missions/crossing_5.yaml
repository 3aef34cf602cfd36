# Five UAVs on a 10 m circle swap antipodally through its centre and back: a crossing
# flow through one point with each target 5.9 m from two others, inside their sensing radius (d_c = 8 m),
# the case where a navigation function either deadlocks short of the targets or orbits them.
format_version: 1
name: crossing_5
description: Five UAVs cross through one point to targets inside each other's sensing radius, and back.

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

points:                      # a 5 m circle about (0, 30) ENU at 8 m; g_i is opposite s_i
  s1: {enu_m: [5.000, 30.000, 8], yaw_deg: 0}
  g1: {enu_m: [-5.000, 30.000, 8], yaw_deg: 0}
  s2: {enu_m: [1.545, 34.755, 8], yaw_deg: 0}
  g2: {enu_m: [-1.545, 25.245, 8], yaw_deg: 0}
  s3: {enu_m: [-4.045, 32.939, 8], yaw_deg: 0}
  g3: {enu_m: [4.045, 27.061, 8], yaw_deg: 0}
  s4: {enu_m: [-4.045, 27.061, 8], yaw_deg: 0}
  g4: {enu_m: [4.045, 32.939, 8], yaw_deg: 0}
  s5: {enu_m: [1.545, 25.245, 8], yaw_deg: 0}
  g5: {enu_m: [-1.545, 34.755, 8], yaw_deg: 0}

schedule:
  start_s: 2.0
  hop_time_s: 30.0           # the ring resolves as a roundabout, which took 20-26 s for the 10 m swap (measured)
  hold_s: 6.0
  end_s: 74.0

vehicles:
  - {sysid: 1, airframe: paper_quad, start: s1, route: [g1, s1]}
  - {sysid: 2, airframe: paper_quad, start: s2, route: [g2, s2]}
  - {sysid: 3, airframe: paper_quad, start: s3, route: [g3, s3]}
  - {sysid: 4, airframe: paper_quad, start: s4, route: [g4, s4]}
  - {sysid: 5, airframe: paper_quad, start: s5, route: [g5, s5]}

controller:
  k: 1
  X: 0.3
  a0: 1.0
  lambda: 0.1
  sigma: 2.0
  safety_distance_m: 1.5
  sensing_radius_m: 8.0
  max_neighbours: 4
  attitude_weight: 0.0075
  attitude_axis_weights: [1.0, 0.9, 0.8]
  position_scale_m: 6.0
  gain_K: 80.0
  gain_c: 100.0
  damping_linear_1_s: 2.5
  damping_angular_1_s: 15.0
  theta_floor: 0.05
  camera: {half_angle_deg: 45.0, range_m: 15.0, enabled: false}
  gp: {enabled: false, switch_on_s: null, window_n: 250, sample_hz: 10.0, kernel: se_iso,
       forgetting_factor: 1.0, confidence_delta: 0.95, refit_period_s: 5.0}

safety:
  contact_distance_m: 0.5
  ground_tolerance_m: 0.1
