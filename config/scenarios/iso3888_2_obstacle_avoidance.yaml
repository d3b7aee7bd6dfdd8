# ISO 3888-2:2011 obstacle avoidance ("moose test"), closed loop: eps_sim's path-following driver steers the
# seed-000 car (brush tyres, 3-DOF, the column-EPS assist law) through the 61 m course at 45 km/h (at 60 km/h
# the car on brush tyres saturates, 9.8 m/s^2, and the model driver knocks cones down);
# `eps-sim analyze` judges the run against the cones (eps_sim.analysis.lane_change).
format: eps_sim/scenario/1
name: iso3888_2_obstacle_avoidance
description: "ISO 3888-2 obstacle avoidance, 45 km/h, path-following driver, seed-000 car on brush tyres"
vehicle: vehicles/seed000_luo2020.yaml
controller: controllers/column_eps_default.yaml
model: {dof: roll3dof, linear: false, tyre_model: brush}
timing:
  dt: {value: 0.001, unit: s, source: "lockstep default (1 kHz)"}
  duration: {value: 8.0, unit: s, note: "30 m run-up and the 61 m course at 45 km/h"}
driver:
  mode: angle
  speed: {type: constant, value: {value: 12.5, unit: m/s, note: "45 km/h; the standard's test raises the entry speed run by run"}}
  path:
    type: obstacle_avoidance
    vehicle_width: {value: 1.8, unit: m, source: chosen, note: "a mid-size car; sizes the lanes (Table 1)"}
    wheelbase: {value: 2.5, unit: m, source: "the car's a + b (vehicles/seed000_luo2020.yaml)"}
    start_x: {value: 30.0, unit: m}
    preview_time: {value: 0.6, unit: s, source: chosen, note: "the short course needs a short preview"}
    response_lag: {value: 0.1, unit: s, source: chosen, note: "tuned: passes with 35 mm to spare"}
    understeer_gradient: {value: 0.003, unit: "rad*s^2/m", source: chosen, note: "the car on brush tyres at 5-6 m/s^2"}
lockstep: {timeout: 10.0, on_timeout: error}
