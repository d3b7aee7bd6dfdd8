# ISO 3888-1:2018 double lane change, closed loop: eps_sim's path-following driver steers the seed-000 car
# (brush tyres, 3-DOF, the column-EPS assist law) through the course at 80 km/h; `eps-sim analyze` judges
# the run against the cones (eps_sim.analysis.lane_change).
format: eps_sim/scenario/1
name: iso3888_1_double_lane_change
description: "ISO 3888-1 double lane change, 80 km/h, path-following driver, seed-000 car on brush tyres"
vehicle: vehicles/seed000_luo2020.yaml
controller: controllers/column_eps_default.yaml
model: {dof: roll3dof, linear: false, tyre_model: brush}
timing:
  dt: {value: 0.001, unit: s, source: "lockstep default (1 kHz)"}
  duration: {value: 8.0, unit: s, note: "30 m run-up and the 125 m course at 80 km/h"}
driver:
  mode: angle
  speed: {type: constant, value: {value: 22.222, unit: m/s, note: "80 km/h (ISO 3888-1 §5: 80 km/h +-3)"}}
  path:
    type: double_lane_change
    vehicle_width: {value: 1.8, unit: m, source: chosen, note: "a mid-size car; sizes the lanes (Table 1)"}
    wheelbase: {value: 2.5, unit: m, source: "the car's a + b (vehicles/seed000_luo2020.yaml)"}
    start_x: {value: 30.0, unit: m}
    preview_time: {value: 0.7, unit: s, source: "the driver's default"}
    response_lag: {value: 0.2, unit: s, source: "the driver's default"}
    understeer_gradient: {value: 0.0015, unit: "rad*s^2/m", source: chosen,
                          note: "the car on brush tyres at 4 m/s^2; with 0 it runs wide after each change"}
lockstep: {timeout: 10.0, on_timeout: error}
