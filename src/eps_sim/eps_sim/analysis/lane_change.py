"""ISO 3888-1 / ISO 3888-2 severe lane changes (closed loop): did the car stay inside the cones?

The run of a path driver (scenario ``driver.path``) is judged on the course it drove, rebuilt from the
scenario's path section (eps_sim.driver.lane_change): the car's footprint between its axles -- the four
points at the front and rear axle, half the path's ``vehicle_width`` to either side of the centre line,
placed by the recorded pose (x, y, psi) -- must stay between the cone rows of every gated section while a
point is in that section's x range. Cones are points and the lane limits the lines through them (the
standards draw the limits tangent to the cone bases); the overhangs ahead of the front and behind the
rear axle are not modelled, so a clean verdict here is necessary, not sufficient, for a clean run on a
track. A point outside a lane is a cone down: the run fails, naming the section, the side, the time and
by how much.
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..driver.lane_change import DoubleLaneChangeCourse
from .signals import RunSignals

#: the footprint points: (along the heading from the CG: +a front / -b rear axle, across: +-half width)
POINTS = ("front left", "front right", "rear left", "rear right")


def course_of(path: Any) -> DoubleLaneChangeCourse:
    """The course a path driver with these parameters drove."""
    return path.course()


def footprint(run: RunSignals, half_width: float) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """(x, y) over time of the four axle points of the footprint (POINTS)."""
    x, y, psi = run["vehicle.x"], run["vehicle.y"], run["vehicle.psi"]
    body = (run.vehicle or {}).get("body", {})
    front, rear = float(body.get("cg_to_front_axle", 0.0)), float(body.get("cg_to_rear_axle", 0.0))
    c, s = np.cos(psi), np.sin(psi)
    out = {}
    for name, along, across in ((POINTS[0], front, half_width), (POINTS[1], front, -half_width),
                                (POINTS[2], -rear, half_width), (POINTS[3], -rear, -half_width)):
        out[name] = (x + along * c - across * s, y + along * s + across * c)
    return out


def lane_change_metrics(run: RunSignals, path: Any) -> dict[str, Any]:
    """The verdict and the figures of a closed-loop ISO 3888 run (see the module doc)."""
    course = course_of(path)
    points = footprint(run, 0.5 * path.vehicle_width)
    t = run.time
    gates = []
    first_down = None
    for gate in course.gates:
        clearance = math.inf            # least distance of any footprint point inside the lane to a row
        down = None
        for name, (px, py) in points.items():
            inside = (px >= gate.x_start) & (px <= gate.x_end)
            if not inside.any():
                continue
            left = gate.left_y - py[inside]
            right = py[inside] - gate.right_y
            margin = np.minimum(left, right)
            clearance = min(clearance, float(margin.min()))
            bad = np.flatnonzero(margin < 0.0)
            if bad.size and (down is None or t[inside][bad[0]] < down["time_s"]):
                i = bad[0]
                side = "left" if left[i] < right[i] else "right"
                down = {"point": name, "side": side, "time_s": float(t[inside][i]),
                        "outside_by_m": float(-margin[bad].min())}
        reached = math.isfinite(clearance)
        gates.append({"section": gate.number, "x_start_m": gate.x_start, "x_end_m": gate.x_end,
                      "width_m": gate.width, "left_y_m": gate.left_y, "right_y_m": gate.right_y,
                      "reached": reached, "clearance_m": clearance if reached else None, "cone_down": down})
        if down is not None and (first_down is None or down["time_s"] < first_down["time_s"]):
            first_down = dict(down, section=gate.number)
    completed = all(g["reached"] for g in gates)
    x = run["vehicle.x"]
    in_course = (x >= course.start_x) & (x <= course.end_x)
    out: dict[str, Any] = {
        "course": course.standard, "direction": course.direction, "vehicle_width_m": course.vehicle_width,
        "lane_offset_m": course.lane_offset, "course_length_m": course.length,
        "passed": completed and first_down is None, "completed": completed, "first_cone_down": first_down,
        "gates": gates,
        "footprint": "the four axle points at half the vehicle width (overhangs not modelled)",
    }
    if in_course.any():
        entry = int(np.flatnonzero(in_course)[0])
        out["entry_speed_m_s"] = float(run["vehicle.speed"][entry]) if "vehicle.speed" in run else None
        out["time_in_course_s"] = float(t[in_course][-1] - t[in_course][0])
        for name, key in (("vehicle.a_y", "peak_lateral_acceleration_m_s2"), ("vehicle.r", "peak_yaw_rate_rad_s"),
                          ("plant.theta_h", "peak_handwheel_angle_rad"),
                          ("plant.handwheel_torque", "peak_handwheel_torque_n_m")):
            if name in run:
                out[key] = float(np.max(np.abs(run.signals[name][in_course])))
    return out
