# The paper's seven-UAV aerial-filming mission (seed/paper.tex §V).
#
# Paper frame: positions q1..q7 are written with z up. We read them as local ENU
# (x east, y north, z up) at the origin below, so "cameras along x" is a heading of
# 90 deg (east). Mission time t = 0 is when every UAV holds its start pose; UAV i starts
# at q_i, and every 8 s each UAV moves on: q_i -> q_{i+1}, the one landed at q7 takes off
# to q1 (PAPER_NOTES 18: hop m departs at 8 m s, so a UAV starting at q1 is at q6 at
# 40 s, q7 at 48 s, q1 at 56 s; the cycle is 56 s). The paper's "same maneuver at 125 s"
# is off the cycle: the nearest passes of q1 are at 112 s and 168 s; the mission runs
# 168 s (three cycles) so both are flown.
# Known saddle (PAPER_NOTES 7): q7, q1, q6 are collinear, so the UAV landing at q7 and
# the one taking off to q1 fly head-on along one line, meeting near (130, -32, 6).
format_version: 1
name: aerial_filming
description: >
  Seven UAVs hop around q1..q7 every 8 s with cameras along the paper's x axis;
  a wind gust and a force/torque step from 50 s, GP compensation from 80 s.

origin:                      # PX4 SITL's default home (PX4_HOME_LAT/LON/ALT), Zurich
  lat_deg: 47.397742
  lon_deg: 8.545594
  alt_m: 488.0               # AMSL of the local ground, z = 0

airframes:
  paper_quad:                # paper §V
    mass_kg: 1.3
    diagonal_m: 0.45
    inertia_kg_m2: [0.02, 0.02, 0.04]
    max_speed_m_s: 8.0       # assumed for a 450 mm quad; the longest hop (q6->q7, 33.5 m in 8 s) needs >= 5.6 m/s at 4 m/s^2
    max_accel_m_s2: 4.0      # assumed (about 0.4 g of spare thrust)

points:                      # paper §V, ENU metres; yaw 90 = camera along the paper's +x
  q1: {enu_m: [130, -40, 10], yaw_deg: 90}
  q2: {enu_m: [140, -40, 10], yaw_deg: 90}
  q3: {enu_m: [140, -50, 10], yaw_deg: 90}
  q4: {enu_m: [140, -60, 10], yaw_deg: 90}
  q5: {enu_m: [130, -60, 15], yaw_deg: 90}
  q6: {enu_m: [130, -50, 15], yaw_deg: 90}
  q7: {enu_m: [130, -20, 0], yaw_deg: 90}      # on the ground: takeoff / landing point

schedule:
  start_s: 0.0               # first hop departs at t = 0 (PAPER_NOTES 18)
  hop_time_s: 8.0            # "every eight seconds"
  hold_s: 0.0
  end_s: 168.0               # three 56 s cycles; includes the 125 s maneuver

vehicles:
  - {sysid: 1, airframe: paper_quad, start: q1, route: [q2, q3, q4, q5, q6, q7, q1], repeat: true}
  - {sysid: 2, airframe: paper_quad, start: q2, route: [q3, q4, q5, q6, q7, q1, q2], repeat: true}
  - {sysid: 3, airframe: paper_quad, start: q3, route: [q4, q5, q6, q7, q1, q2, q3], repeat: true}
  - {sysid: 4, airframe: paper_quad, start: q4, route: [q5, q6, q7, q1, q2, q3, q4], repeat: true}
  - {sysid: 5, airframe: paper_quad, start: q5, route: [q6, q7, q1, q2, q3, q4, q5], repeat: true}
  - {sysid: 6, airframe: paper_quad, start: q6, route: [q7, q1, q2, q3, q4, q5, q6], repeat: true}
  - {sysid: 7, airframe: paper_quad, start: q7, route: [q1, q2, q3, q4, q5, q6, q7], repeat: true}

controller:
  k: 1                       # paper §V
  X: 0.3                     # threshold on G normalized to 1 in free space (PAPER_NOTES 2); navfn default
  a0: 1.0                    # f_i(0); the paper gives no value
  lambda: 0.1                # RVF lambda; the paper gives no value (navfn default)
  sigma: 2.0                 # RVF sigma; the paper gives no value (navfn default)
  safety_distance_m: 1.5     # r_i + r_j, the paper's "activated at 1.5 m" (PAPER_NOTES 6)
  sensing_radius_m: 8.0      # d_c, sized for the 7.9 m/s peak of the q6->q7 hop (PAPER_NOTES 6; navfn default)
  max_neighbours: 6          # all others: exact relations for s = 7
  attitude_weight: 0.0075    # w_R (navfn default)
  attitude_axis_weights: [1.0, 0.9, 0.8]   # G-hat, distinct (PAPER_NOTES 1)
  position_scale_m: 6.0      # l (PAPER_NOTES 4; navfn default)
  gain_K: 80.0               # K_i (companion.core.control default)
  gain_c: 100.0              # > K (Theorem 1)
  damping_linear_1_s: 2.5    # F_d = -D xi (companion.core.control defaults)
  damping_angular_1_s: 15.0
  theta_floor: 0.05          # regularizes theta at xi = 0 (PAPER_NOTES 8)
  camera:
    half_angle_deg: 45.0     # PAPER_NOTES 5
    range_m: 15.0
    enabled: true
  gp:
    enabled: true
    switch_on_s: 80.0        # paper: compensation "around second 80"
    window_n: 250            # paper: n = 250
    sample_hz: 10.0          # ~25 s window (PAPER_NOTES 14)
    kernel: se_iso           # paper: isotropic squared exponential
    forgetting_factor: 1.0
    confidence_delta: 0.95   # Lemma 1: the bound holds with probability >= 0.95
    refit_period_s: 5.0

disturbances:                # paper: "around second 50" (PAPER_NOTES 19); magnitudes ours
  wind:
    mean_enu_m_s: [0.0, 0.0, 0.0]
    gusts:
      - start_s: 50.0
        build_up_s: 2.0      # 1-cos build-up, within the 1-3 s of PAPER_NOTES 19
        hold_s: 120.0        # stays up to the end of the mission
        peak_m_s: 5.0        # paper: "wind gusts of up to 5 m/s"
        direction_enu: [0.0, 1.0, 0.0]   # towards north, across the cameras' axis
    turbulence: null
  wrenches:
    - start_s: 50.0
      duration_s: null       # until the end
      sysids: all
      force_enu_n: [0.5, 1.0, 0.0]      # ~8 % of the 12.7 N weight
      torque_frd_nm: [0.01, 0.01, 0.02] # ~0.5 rad/s^2 about x and y at I = 0.02 kg m^2

safety:
  contact_distance_m: 0.5    # 450 mm frame plus propellers (DESIGN §4)
  ground_tolerance_m: 0.1
