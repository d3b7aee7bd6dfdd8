"""The physics, without ROS: tyres, vehicle bodies, the steering column, integrators."""

#: The slowest longitudinal speed (m/s) the vehicle models take: every lateral model divides by u,
#: and standstill is not modelled. The driver's speed profiles are checked against it on loading.
MINIMUM_SPEED = 0.1
