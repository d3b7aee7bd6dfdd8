# The default column EPS (column_eps_default.yaml: its boost curve, filters and limits, taken whole by
# `extends`) with supervision (eps_sim.control.supervision, docs/MODEL.md §10b): a current-tracking
# monitor, a torque-sensor range, rate and two-channel check, a winding-temperature estimate that derates the
# assist, and the safe state a tripped monitor starts (the assist ramped out in 0.2 s, latched).
# The numbers are chosen (no seed gives an ECU's supervision); `note` says why. The supervision's
# states are on /eps/status.
format: eps_sim/controller/1
extends: column_eps_default.yaml
name: column_eps_supervised
description: "Default column EPS with current-tracking, torque-sensor and thermal supervision and a ramped safe state (chosen)"

supervision:
  current_tracking:
    error_limit:   {value: 5.0, unit: A, chosen: true, source: "chosen",
                    note: "an ideal current loop tracks to the step; 5 A (3 N*m at the column) is a clear failure"}
    debounce_time: {value: 0.01, unit: s, chosen: true, source: "chosen",
                    note: "10 steps: a single late or lost frame does not trip it"}
  torque_sensor:
    range:         {value: 20.0, unit: "N*m", chosen: true, source: "chosen",
                    note: "beyond the sensor's electrical span: a wiring or sensor fault, not a driver (a robot's 0.7 Hz weave from rest peaks at 10 N*m)"}
    rate_limit:    {value: 500.0, unit: "N*m/s", chosen: true, source: "chosen",
                    note: "0.5 N*m in one 1 ms step: far above a hand's twist rate, below a signal's drop to 0"}
    debounce_time: {value: 0.0, unit: s, chosen: true, source: "chosen",
                    note: "one implausible step trips it"}
    channel_mismatch: {value: 0.5, unit: "N*m", chosen: true, source: "chosen",
                       note: "the two channels of a dual torque sensor agree to a few % of its span"}
  thermal:
    thermal_resistance:  {value: 0.8, unit: "K/W", chosen: true, source: "chosen",
                          note: "winding to ambient of a column EPS motor; 30 A continuous settles at the derating start"}
    thermal_capacitance: {value: 250.0, unit: "J/K", chosen: true, source: "chosen",
                          note: "tau = 200 s; 60 A of parking effort heats it by ~1.7 K/s"}
    ambient_temperature: {value: 25.0, unit: degC, chosen: true, source: "chosen",
                          note: "a mild day under the dashboard"}
    derating_start:      {value: 110.0, unit: degC, chosen: true, source: "chosen",
                          note: "40 K of linear derating below derating_end"}
    derating_end:        {value: 150.0, unit: degC, chosen: true, source: "chosen",
                          note: "below class-F insulation (155 degC)"}
    minimum_fraction:    {value: 0.3, unit: "1", chosen: true, source: "chosen",
                          note: "limp assist: 30 % of the law's"}
  safe_state:
    ramp_time: {value: 0.2, unit: s, chosen: true, source: "chosen",
                note: "assist ramped out, not cut: no torque step at the handwheel"}
