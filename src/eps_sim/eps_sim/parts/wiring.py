"""Who feeds whom: the one table of the one-step exchange between the four parts.

Each row is ``(destination part, input slot, source part, output)``. :func:`compile_gather`
turns this table into a function of straight-line copies (:func:`gather_code`), which the
batch engines call before every step; the ROS nodes read the same rows through the topic table
(eps_sim.nodes.exchange: which message field carries which output, eps_sim.nodes.topics). Source outputs live on the
part (driver, controller) or on its model (``plant.column``, ``vehicle.body``); the
driver's input slots are on ``driver.obs``. ``psi@quaternion`` is the yaw as a subscriber of
/vehicle/odom reads it back from the orientation quaternion (eps_sim.parts.frames).
"""
from __future__ import annotations

from typing import Callable, Collection, Mapping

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
    ("controller", "torsion_bar_torque_2", "plant", "torsion_bar_torque_2"),   # a channel check only
    ("controller", "vehicle_speed", "vehicle", "speed"),
    ("controller", "vehicle_speed_signal", "vehicle", "speed_signal"),       # speed-signal faults only
    ("controller", "column_angle", "plant", "theta_c"),
    ("controller", "column_rate", "plant", "omega_c"),
    ("controller", "motor_current", "plant", "motor_current"),
    ("plant", "handwheel_input", "driver", "handwheel_angle|handwheel_torque"),
    ("plant", "handwheel_rate", "driver", "handwheel_rate"),
    ("plant", "motor_input", "controller", "motor_command"),
    ("plant", "steering_axis_moment", "vehicle", "steering_axis_moment"),
    ("plant", "lateral_acceleration", "vehicle", "a_y"),      # a fault's conditional start only
    ("vehicle", "road_wheel_angle", "plant", "road_wheel_angle"),
    ("vehicle", "speed", "driver", "speed"),
    ("vehicle", "longitudinal_force", "driver", "longitudinal_force"),    # the longitudinal DOF only
)


def source_output(src_attr: str, handwheel_mode: str) -> str:
    """Resolve the mode-dependent source ``handwheel_angle|handwheel_torque``."""
    if "|" in src_attr:
        angle, torque = src_attr.split("|")
        return angle if handwheel_mode == "angle" else torque
    return src_attr


def holder_local(part: str, relative: str) -> str:
    """The local name generated code gives a holder: ``plant`` for the part itself (``relative``
    empty), ``plant_column`` for ``plant.column``."""
    return f"{part}{relative}".replace(".", "_")


def gather_code(handwheel_mode: str, unread: Mapping[str, Collection[str]] | None = None,
                ) -> tuple[dict[str, str], list[str]]:
    """The source of one gather over the part objects ``driver``, ``controller``, ``plant``, ``vehicle``.

    Returns ``(holders, statements)``: ``holders`` maps a local name to the holder it stands for
    (``plant_column`` -> ``plant.column``, ``driver_obs`` -> ``driver.obs`` ...), to be bound
    before ``statements`` run (once: a part keeps its model and its observation); ``statements``
    are the copies of the rows of WIRING, one line each, without indentation.

    No row may see a slot another row wrote in the same gather, so the order of the rows
    cannot leak a step-k value into another part's step-k input: when some slot is also a
    source of the gather, all sources are read into locals before any slot is written;
    otherwise (WIRING as it stands: slots and outputs are different attributes or live on
    different objects) each row is one straight copy.

    ``unread`` maps a destination part to input slots its ``step`` never reads (e.g.
    :attr:`DriverPart.unread_inputs <eps_sim.parts.DriverPart.unread_inputs>`: an open-loop
    driver ignores its observation, and its ROS node subscribes to nothing); those rows are
    left out, which cannot change any output. The code calls ``yaw_through_quaternion``
    (eps_sim.parts.frames), which the namespace it runs in must provide.
    """
    unread = unread or {}
    holders: dict[str, str] = {}  # local name -> holder expression

    def holder(part: str, relative: str) -> str:
        name = holder_local(part, relative)
        if name != part:
            holders[name] = f"{part}{relative}"
        return name

    rows = []  # (slot holder, slot, value expression) of the kept rows
    sources = set()  # (holder, attribute) the kept rows read
    for dst, slot, src, attr in WIRING:
        if slot in unread.get(dst, ()):
            continue
        source = holder(src, OUTPUT_HOLDER[src])
        if attr == "psi@quaternion":
            value = f"yaw_through_quaternion({source}.phi, {source}.psi)"
            sources.update({(source, "phi"), (source, "psi")})
        else:
            output = source_output(attr, handwheel_mode)
            value = f"{source}.{output}"
            sources.add((source, output))
        rows.append((holder(dst, INPUT_HOLDER[dst]), slot, value))
    if any((target, slot) in sources for target, slot, _ in rows):  # reads first, then writes
        statements = [f"s{i} = {value}" for i, (_, _, value) in enumerate(rows)]
        statements += [f"{target}.{slot} = s{i}" for i, (target, slot, _) in enumerate(rows)]
    else:
        statements = [f"{target}.{slot} = {value}" for target, slot, value in rows]
    return holders, statements


def compile_gather(handwheel_mode: str, unread: Mapping[str, Collection[str]] | None = None,
                   ) -> Callable[[object, object, object, object], None]:
    """A function ``gather(driver, controller, plant, vehicle)`` doing every row of WIRING.

    The straight-line code of :func:`gather_code`; the holders (``plant.column``,
    ``driver.obs`` ...) are looked up on each call, into locals.
    """
    holders, statements = gather_code(handwheel_mode, unread)
    lines = [f"{name} = {expression}" for name, expression in holders.items()] + statements
    code = "def gather(driver, controller, plant, vehicle):\n" + "".join(f"    {line}\n" for line in lines or ["pass"])
    namespace: dict[str, object] = {"yaw_through_quaternion": yaw_through_quaternion}
    exec(compile(code, "<eps_sim.parts.wiring.gather>", "exec"), namespace)  # noqa: S102 - generated from WIRING
    return namespace["gather"]  # type: ignore[return-value]
