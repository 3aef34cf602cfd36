# Two airframes in one world, for the mock's tests (unit and integration).
# Both vehicles start 200 m up and stay disarmed, so they fall freely for seconds with
# no ground contact. The wrench, in mission time from 0.1 s for 1 s (early, while they
# still fall slowly, so air drag changes little across its edges), rolls both about body
# x and pushes both up with the light vehicle's weight (1.0 kg x 9.80665 m/s^2); a second
# one pushes vehicle 2 alone 1 N east from 0.5 s to the end.
format_version: 1
name: two_airframes
origin: {lat_deg: 47.397742, lon_deg: 8.545594, alt_m: 488.0}
airframes:
  light:
    mass_kg: 1.0
    diagonal_m: 0.35
    inertia_kg_m2: [0.01, 0.012, 0.02]
    max_speed_m_s: 8.0
    max_accel_m_s2: 4.0
  heavy:
    mass_kg: 2.6
    diagonal_m: 0.55
    inertia_kg_m2: [0.05, 0.06, 0.09]
    max_speed_m_s: 6.0
    max_accel_m_s2: 3.0
schedule: {start_s: 0.0, hop_time_s: 8.0, end_s: 10.0}
vehicles:                       # listed out of sysid order on purpose
  - {sysid: 2, airframe: heavy, start: {ned_m: [5, 0, -200], yaw_deg: 0}}
  - {sysid: 1, airframe: light, start: {ned_m: [0, 0, -200], yaw_deg: 0}}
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
  gp: {enabled: false, switch_on_s: null, window_n: 250, sample_hz: 10.0, kernel: se_iso,
       forgetting_factor: 1.0, confidence_delta: 0.95, refit_period_s: 5.0}
disturbances:
  wind:
    mean_ned_m_s: [0, 0, 0]
    gusts:
      - {start_s: 1.25, build_up_s: 2.0, hold_s: 3.0, peak_m_s: 1.0, direction_ned: [1, 0, 0]}
  wrenches:
    - start_s: 0.1
      duration_s: 1.0
      sysids: all
      force_enu_n: [0.0, 0.0, 9.80665]
      torque_frd_nm: [0.02, 0.0, 0.0]
    - {start_s: 0.5, duration_s: null, sysids: [2], force_enu_n: [1.0, 0.0, 0.0]}
