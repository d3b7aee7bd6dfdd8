# A controllability criterion for `eps-sim faults` (eps_sim/analysis/controllability.py, docs/MODEL.md §10d):
# the class of a fault's reaction from what the car does (the largest lateral deviation from the
# fault-free run within 2 s of the fault) and what the driver feels (the handwheel-torque step). ISO 26262-3
# defines the classes C0-C3 by the share of drivers who keep control, which a simulation cannot measure: these
# thresholds are a proxy, chosen (no seed gives one), from the room a car has in its lane. A class holds
# when both figures are at most its limits; the first class that holds is the fault's; none: C3.
format: eps_sim/controllability/1
name: lane_margin
description: "Controllability proxy from the lateral deviation within 2 s and the handwheel-torque step (chosen)"
C0:
  lateral_deviation: {value: 0.05, unit: m, chosen: true, source: "chosen", note: "lane keeping noise: unnoticed"}
  handwheel_torque_step: {value: 0.5, unit: "N*m", chosen: true, source: "chosen", note: "below a driver's feel on centre"}
C1:
  lateral_deviation: {value: 0.3, unit: m, chosen: true, source: "chosen",
                      note: "well inside the ~0.7 m each side a 1.8 m car has in a 3.25 m lane"}
  handwheel_torque_step: {value: 3.0, unit: "N*m", chosen: true, source: "chosen",
                          note: "a manual car's highway effort: any driver holds it"}
C2:
  lateral_deviation: {value: 0.7, unit: m, chosen: true, source: "chosen", note: "still inside the lane"}
  handwheel_torque_step: {value: 6.0, unit: "N*m", chosen: true, source: "chosen",
                          note: "a manual car's parking effort: most drivers hold it"}
