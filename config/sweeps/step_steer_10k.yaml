# 10 000 variants of the default step steer (config/scenarios/step_steer.yaml, 6 s at 1 kHz): the
# steering feel and the car's response over the torsion-bar stiffness, the front tyres' cornering
# stiffness, the speed and the handwheel step, sampled as a Latin hypercube. Every metric of
# `eps-sim analyze` is kept (ISO 7401 step: response times, gains, overshoot; EPS torques, current).
#   eps-sim sweep config/sweeps/step_steer_10k.yaml --out out/sweep
format: eps_sim/sweep/1
name: step_steer_10k
description: "Step steer over K_s, C_alpha,f, speed and handwheel amplitude (Latin hypercube, 10 000 variants)"
scenario: ../scenarios/step_steer.yaml
parameters:
  vehicle.steering.torsion_bar_stiffness: {low: 80.0, high: 200.0}          # N*m/rad (seed 001: 115)
  vehicle.tyres.front_cornering_stiffness: {low: 35000.0, high: 65000.0}    # N/rad per axle (seed 000: 50 000)
  driver.speed.value: {low: 15.0, high: 35.0}                              # m/s
  driver.manoeuvre.amplitude: {low: 0.1, high: 0.5}                        # rad at the handwheel
sampling: {method: lhs, n: 10000, seed: 1}
metrics: all
