# Manual steering: the assist motor is not driven (zero current); the mechanics of the column,
# the motor rotor and its gear remain. With output: voltage the command cancels the back-EMF so
# the current stays zero (an open bridge, not a short-circuited motor).
format: eps_sim/controller/1
name: manual
description: "No assist: manual steering through the EPS mechanics (zero motor current)"

mode: none
output: current
