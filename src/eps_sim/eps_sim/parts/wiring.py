"""Who feeds whom: the one table of the one-step exchange between the four parts.

Each row is ``(destination part, input slot, source part, output)``. The batch engine
compiles this table into one straight-line gather function; the ROS nodes map the same
rows onto topics and message fields (eps_sim.nodes.topics). Source outputs live on the
part (driver, controller) or on its model (``plant.column``, ``vehicle.body``); the
driver's input slots are on ``driver.obs``. ``psi@quaternion`` is the yaw as a subscriber of
/vehicle/odom reads it back from the orientation quaternion (eps_sim.parts.frames).
"""
from __future__ import annotations

from typing import Callable

from .frames import yaw_through_quaternion

#: Where each part's outputs and input slots live, relative to the part object.
OUTPUT_HOLDER = {"driver": "", "controller": "", "plant": ".column", "vehicle": ".body"}
INPUT_HOLDER = {"driver": ".obs", "controller": "", "plant": "", "vehicle": ""}

#: (destination part, input slot, source part, source output). ``handwheel_input`` of the
#: plant is the driver's angle in angle mode and its torque in torque mode.
WIRING: tuple[tuple[str, str, str, str], ...] = (
    ("driver", "x", "vehicle", "x"),
    ("driver", "y", "vehicle", "y"),
    ("driver", "psi", "vehicle", "psi@quaternion"),
    ("driver", "v", "vehicle", "v"),
    ("driver", "r", "vehicle", "r"),
    ("driver", "speed", "vehicle", "speed"),
    ("driver", "handwheel_angle", "plant", "theta_h"),
    ("driver", "handwheel_rate", "plant", "omega_h"),
    ("controller", "torsion_bar_torque", "plant", "torsion_bar_torque"),
    ("controller", "vehicle_speed", "vehicle", "speed"),
    ("controller", "column_angle", "plant", "theta_c"),
    ("controller", "column_rate", "plant", "omega_c"),
    ("controller", "motor_current", "plant", "motor_current"),
    ("plant", "handwheel_input", "driver", "handwheel_angle|handwheel_torque"),
    ("plant", "handwheel_rate", "driver", "handwheel_rate"),
    ("plant", "motor_input", "controller", "motor_command"),
    ("plant", "steering_axis_moment", "vehicle", "steering_axis_moment"),
    ("vehicle", "road_wheel_angle", "plant", "road_wheel_angle"),
    ("vehicle", "speed", "driver", "speed"),
)


def source_output(src_attr: str, handwheel_mode: str) -> str:
    """Resolve the mode-dependent source ``handwheel_angle|handwheel_torque``."""
    if "|" in src_attr:
        angle, torque = src_attr.split("|")
        return angle if handwheel_mode == "angle" else torque
    return src_attr


def compile_gather(handwheel_mode: str) -> Callable[[object, object, object, object], None]:
    """A function ``gather(driver, controller, plant, vehicle)`` doing every row of WIRING.

    It reads all sources into locals first and only then writes the slots, so the order of
    the rows cannot leak a step-k value into another part's step-k input.
    """
    reads, writes = [], []
    for i, (dst, slot, src, attr) in enumerate(WIRING):
        holder = f"{src}{OUTPUT_HOLDER[src]}"
        if attr == "psi@quaternion":
            reads.append(f"    s{i} = yaw_through_quaternion({holder}.phi, {holder}.psi)")
        else:
            reads.append(f"    s{i} = {holder}.{source_output(attr, handwheel_mode)}")
        writes.append(f"    {dst}{INPUT_HOLDER[dst]}.{slot} = s{i}")
    code = "def gather(driver, controller, plant, vehicle):\n" + "\n".join(reads + writes) + "\n"
    namespace: dict[str, object] = {"yaw_through_quaternion": yaw_through_quaternion}
    exec(compile(code, "<eps_sim.parts.wiring.gather>", "exec"), namespace)  # noqa: S102 - generated from WIRING
    return namespace["gather"]  # type: ignore[return-value]
