"""The four lockstep participants as plain Python objects (no ROS): the one-step exchange.

Each part has *input slots* (plain float attributes) and *outputs* (attributes of the part,
valid after ``step``). The exchange contract, shared by the ROS nodes and the batch engine:

* step k computes a part's step-k outputs from its own state and the inputs that other
  parts produced at step k-1 (zero-order hold over [t_{k-1}, t_k]);
* so every step is *gather* (copy every k-1 output a part needs into its input slots) then
  *compute* (``step(k)`` on every part, in any order).

A ROS node fills the input slots from the messages stamped (k-1)·dt and publishes the
outputs stamped k·dt; the batch engine (eps_sim.batch) copies attributes directly. The
same floats travel either way (float64 message fields), so the trajectories are equal.

Step 0 is the initial condition: each part's outputs right after construction.
"""
from .controller_part import ControllerPart, ReplayedCommand
from .driver_part import DriverPart
from .plant_part import PlantPart
from .vehicle_part import VehiclePart

__all__ = ["ControllerPart", "DriverPart", "PlantPart", "ReplayedCommand", "VehiclePart"]
