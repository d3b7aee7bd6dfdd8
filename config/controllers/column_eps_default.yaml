# Default assist law of the column EPS, for the seed-001 steering hardware (Ning & Tan 2013, §1.3-1.4:
# K_a = 0.02 N*m/A, G_a = 30, i.e. 0.6 N*m at the column per ampere; K_s = 115 N*m/rad).
# No seed paper gives a controller: every number below is `chosen: true`, and `note` says why.
# Units are SI; all torques are at the steering column. Positive = to the left (ISO 8855).
# Table layout: boost_curve.assist_torque has one row per speed breakpoint and one column per
# torque breakpoint; the curve is bilinear, clamped beyond the table, applied odd-symmetrically.
format: eps_sim/controller/1
name: column_eps_default
description: "Speed-sensitive column EPS boost curve with damping, active return and inertia compensation (chosen)"

mode: assist
output: current

boost_curve:
  torque_breakpoints: {value: [0.0, 0.3, 1.0, 1.5, 2.0, 3.0, 4.0, 5.0, 6.0], unit: "N*m", chosen: true,
                       source: "chosen",
                       note: "torsion-bar torque a driver applies: ~0.5-2 N*m cruising, 3-6 N*m parking"}
  speed_breakpoints:  {value: [0.0, 5.0, 10.0, 20.0, 30.0, 40.0], unit: m/s, chosen: true, source: "chosen",
                       note: "parking, manoeuvring, town, rural, highway, motorway"}
  # Ratio assist/driver torque at 6 N*m: 7.5 parking, 5.5, 3.9, 2.4, 1.6 at 30 m/s, 1.1 at 40 m/s.
  # Largest local slope d(assist)/d(torque): 9.5 (parking, 2-4 N*m); the closed loop with the
  # seed-001 column + motor, these filters and a 1 ms controller with one step of delay stays
  # stable up to a local slope of about 84, a gain margin of 8.8 (test/test_assist.py).
  assist_torque:
    unit: "N*m"
    chosen: true
    source: "chosen"
    note: "rows = speeds 0, 5, 10, 20, 30, 40 m/s; 45 N*m at parking is the assist limit (75 A)"
    value:
      - [0.0, 0.0, 3.0, 6.5, 10.5, 20.0, 29.5, 38.0, 45.0]   #  0 m/s
      - [0.0, 0.0, 2.0, 4.5,  7.5, 14.5, 21.5, 28.0, 33.0]   #  5 m/s
      - [0.0, 0.0, 1.2, 3.0,  5.0, 10.0, 15.0, 19.5, 23.5]   # 10 m/s
      - [0.0, 0.0, 0.5, 1.5,  2.8,  6.0,  9.0, 12.0, 14.5]   # 20 m/s
      - [0.0, 0.0, 0.2, 0.8,  1.6,  3.6,  5.6,  7.6,  9.5]   # 30 m/s
      - [0.0, 0.0, 0.1, 0.5,  1.0,  2.4,  3.8,  5.2,  6.5]   # 40 m/s
  deadband: {value: 0.3, unit: "N*m", chosen: true, source: "chosen",
             note: "no assist for sensor offset/noise; acts as a breakpoint (0.3 N*m, 0): the table is 0 up to it"}

# Damping compensation -B(v) * column rate: more at speed for return-overshoot and on-centre
# damping. Small next to the seed's mechanical damping at the column, B_c + G_a^2 B_m = 18.3 N*m*s/rad.
damping:
  speed_breakpoints: {value: [0.0, 10.0, 20.0, 30.0, 40.0], unit: m/s, chosen: true, source: "chosen"}
  gain:              {value: [0.1, 0.2, 0.4, 0.6, 0.8], unit: "N*m*s/rad", chosen: true, source: "chosen",
                      note: "~1 N*m at 30 m/s and 2 rad/s handwheel rate"}

active_return:
  gain:                {value: 2.0, unit: "N*m/rad", chosen: true, source: "chosen",
                        note: "at the column; with the limit below, full return torque beyond 1.5 rad (86 deg)"}
  fade_in_start_speed: {value: 0.5, unit: m/s, chosen: true, source: "chosen",
                        note: "off at standstill: no wheel motion while parked"}
  fade_in_full_speed:  {value: 3.0, unit: m/s, chosen: true, source: "chosen",
                        note: "fully on at manoeuvring speed, where the tyres' aligning torque is weak"}
  torque_threshold:    {value: 1.0, unit: "N*m", chosen: true, source: "chosen",
                        note: "driver holding the wheel: return fades out above this torsion-bar torque"}
  torque_fade_width:   {value: 1.0, unit: "N*m", chosen: true, source: "chosen",
                        note: "return is zero from 2 N*m of driver torque"}
  torque_limit:        {value: 3.0, unit: "N*m", chosen: true, source: "chosen",
                        note: "centring help, never a steering actuator"}

inertia_compensation:
  gain:                       {value: 0.01, unit: "kg*m^2", chosen: true, source: "chosen",
                               note: "about 20 % of J_c + G_a^2 J_m = 0.0494 kg*m^2 (mostly the motor rotor)"}
  acceleration_filter_cutoff: {value: 40.0, unit: Hz, chosen: true, source: "chosen",
                               note: "differenced 1 kHz column rate is noisy; 40 Hz keeps the phase loss small below 10 Hz"}

torque_sensor_cutoff_frequency: {value: 200.0, unit: Hz, chosen: true, source: "chosen",
                                 note: "first-order noise filter; a lower cut-off costs loop phase (stable local boost slope 69 at 100 Hz, 84 at 200 Hz)"}
assist_torque_limit: {value: 45.0, unit: "N*m", chosen: true, source: "chosen",
                      note: "75 A x 0.6 N*m/A: below the current limit, so the motor never runs at its rating continuously"}
current_limit:       {value: 80.0, unit: A, chosen: true, source: "chosen",
                      note: "typical peak current of a 12 V column EPS motor; 48 N*m at the column"}
voltage_limit:       {value: 12.0, unit: V, chosen: true, source: "chosen",
                      note: "12 V supply (output: voltage only); R*80 A = 12 V, so back-EMF shares it at speed"}
