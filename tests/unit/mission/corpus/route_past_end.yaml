# expect: 17:53: vehicles[0].route[1]: route ends at 20 s, after schedule.end_s 15
format_version: 1
name: broken
origin: {lat_deg: 47.397742, lon_deg: 8.545594, alt_m: 488.0}
airframes:
  quad:
    mass_kg: 1.3
    diagonal_m: 0.45
    inertia_kg_m2: [0.02, 0.02, 0.04]
    max_speed_m_s: 8.0
    max_accel_m_s2: 4.0
points:
  a: {enu_m: [0, 0, 10], yaw_deg: 90}
  b: {enu_m: [20, 0, 10], yaw_deg: 270}
schedule: {start_s: 2.0, hop_time_s: 8.0, hold_s: 2.0, end_s: 15.0}
vehicles:
  - {sysid: 1, airframe: quad, start: a, route: [b, a]}
  - {sysid: 2, airframe: quad, start: b, route: [a, b]}
controller:
  k: 1
  X: 0.3
  a0: 1.0
  lambda: 0.1
  sigma: 2.0
  safety_distance_m: 1.5
  sensing_radius_m: 6.0
  max_neighbours: 1
  attitude_weight: 0.02
  attitude_axis_weights: [1.0, 0.9, 0.8]
  position_scale_m: 4.0
  gain_K: 1.0
  gain_c: 1.5
  damping_linear_1_s: 1.5
  damping_angular_1_s: 4.0
  theta_floor: 0.05
  camera: {half_angle_deg: 45.0, range_m: 15.0}
  gp:
    enabled: true
    switch_on_s: 10.0
    window_n: 250
    sample_hz: 10.0
    kernel: se_iso
    forgetting_factor: 1.0
    confidence_delta: 0.05
    refit_period_s: 5.0
disturbances:
  wind:
    mean_enu_m_s: [0.0, 0.0, 0.0]
    gusts:
      - {start_s: 5.0, build_up_s: 2.0, hold_s: 3.0, peak_m_s: 5.0, direction_enu: [0, 1, 0]}
  wrenches:
    - {start_s: 5.0, duration_s: 4.0, sysids: [1], force_enu_n: [0.5, 0, 0], torque_frd_nm: [0, 0, 0.01]}
safety: {contact_distance_m: 0.5, ground_tolerance_m: 0.1}
# also: 18:53: vehicles[1].route[1]: route ends at 20 s, after schedule.end_s 15
