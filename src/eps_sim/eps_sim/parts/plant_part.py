"""The steering column / assist motor plant as a lockstep part."""
from __future__ import annotations

from functools import partial

from ..driver import make_driver_config
from ..faults import plant_faults
from ..models.steering import SteeringColumn
from ..scenario import Scenario
from .wiring import WIRING

#: The plant's input slots that only a fault's conditional start reads (eps_sim.faults), by the
#: signal they carry: the vehicle's outputs wired to the plant (parts.wiring.WIRING).
_VEHICLE_INPUTS = {f"{source}.{output}": slot for part, slot, source, output in WIRING
                   if part == "plant" and source == "vehicle"}


class PlantPart:
    """Inputs (step k-1): handwheel command (torque, or angle and rate), motor command,
    steering-axis moment from the vehicle (and its lateral acceleration, read only when a fault's
    conditional start names it). With the driver's ``input: road_wheel`` the steering is rigid
    (SteeringColumn ``rigid``): the road-wheel angle is the driver's.

    Outputs: the column's angles, rates and torques (attributes of ``column``).
    """

    OUTPUTS = ("theta_h", "omega_h", "theta_c", "omega_c", "theta_m", "omega_m", "road_wheel_angle",
               "road_wheel_rate", "torsion_bar_torque", "torsion_bar_torque_2", "handwheel_torque", "motor_current",
               "motor_voltage", "motor_torque", "assist_torque_column")
    #: What a conditional start of a plant fault can name: the plant's outputs and the vehicle's inputs.
    CONDITION_SIGNALS = tuple(f"plant.{output}" for output in OUTPUTS) + tuple(_VEHICLE_INPUTS)
    #: Input slots only a conditional start reads.
    CONDITION_INPUTS = tuple(slot for slot in _VEHICLE_INPUTS.values() if slot != "steering_axis_moment")

    def __init__(self, scenario: Scenario, handwheel_mode: str, motor_mode: str) -> None:
        rigid = make_driver_config(scenario.driver, str(scenario.path)).input == "road_wheel"
        self.column = SteeringColumn(scenario.vehicle.steering, scenario.timing.dt,
                                     handwheel_mode=handwheel_mode, motor_mode=motor_mode, rigid=rigid)
        self._column_step = self.column.stepper  # the column's bound step variant
        # the scenario's faults of the bus, the power stage, the column and the torque sensor
        # (eps_sim.faults); None without such faults: the command as sent, the column as built
        self.faults = plant_faults(scenario.faults, scenario.timing.dt, scenario.vehicle.steering,
                                   scenario.timing.steps)
        # input slots
        self.handwheel_input = 0.0
        self.handwheel_rate = 0.0
        self.motor_input = 0.0
        self.steering_axis_moment = 0.0
        self.lateral_acceleration = 0.0
        watched = {f.condition.signal for f in scenario.faults if f.condition is not None}
        self._unread_conditions = tuple(slot for slot in self.CONDITION_INPUTS
                                        if not any(_VEHICLE_INPUTS.get(signal) == slot for signal in watched))
        self._schedule = None if self.faults is None else self.faults.schedule
        if self._schedule is not None:
            self._schedule.read_conditions_with(self.condition_reader)

    @property
    def unread_inputs(self) -> tuple[str, ...]:
        """Input slots ``step`` never reads: the handwheel rate in torque mode (the handwheel is
        then a state of the column). The gather leaves these out (see DriverPart.unread_inputs)."""
        rate = ("handwheel_rate",) if self.column.handwheel_mode == "torque" else ()
        return rate + self._unread_conditions

    def condition_reader(self, signal: str):
        """A function of no arguments giving the present value of a signal a conditional start names
        (CONDITION_SIGNALS): at step k's start, its value of step k - 1 (the column's output or the
        vehicle's, in its input slot)."""
        part, name = signal.split(".")
        return partial(getattr, self.column, name) if part == "plant" else \
            partial(getattr, self, _VEHICLE_INPUTS[signal])

    def step(self, k: int) -> None:
        """Step k: the column over [t_k-1, t_k] with the inputs of step k-1 held. With faults
        (eps_sim.faults): the motor command as the faulted bus and power stage deliver it, the
        column's parameters as the active faults change them, the torsion-bar torque it reports as
        the torque sensor's two channels read it."""
        faults = self.faults
        if faults is None:
            self._column_step(self.handwheel_input, self.handwheel_rate, self.motor_input, self.steering_axis_moment)
            return
        column = self.column
        schedule = self._schedule
        if schedule.watching:
            schedule.watch(k)
        if k >= schedule.next_change and faults.enter(k, (column.torsion_bar_torque, column.torsion_bar_torque_2)):
            column.change_parameters(faults.steering)
            self._column_step = column.stepper
        if faults.passthrough:
            command = faults.delivered = self.motor_input
        else:
            command = faults.command(k, self.motor_input, column.motor_current)
        self._column_step(self.handwheel_input, self.handwheel_rate, command, self.steering_axis_moment)
        sensed = faults.sensed
        if sensed is not None:                      # the torque sensor's channels (eps_sim.faults, item 4)
            torque = column.torsion_bar_torque
            first, second = sensed
            if first is not None:
                column.torsion_bar_torque = first(torque, k)
            if second is not None:
                column.torsion_bar_torque_2 = second(torque, k)
