"""The EPS controller as a lockstep part: sensors -> motor current (or voltage) command."""
from __future__ import annotations

import math

from ..control import AssistController
from ..control.supervision import Supervisor, checks_two_channels
from ..faults import has_speed_signal_faults
from ..scenario import Scenario


class ControllerPart:
    """Inputs (step k-1): torsion-bar torque, vehicle speed, column angle/rate, motor current (and the
    torque sensor's second channel, for a supervision that compares the two).

    Outputs: ``motor_command`` (A, or V when the controller outputs voltage), the assist
    telemetry of the controller (``assist_torque``, its components, ``saturated``) and its
    supervision's (``supervision_state``, ``tripped_monitor``, ``assist_scale``, ``winding_temperature``:
    0, 0, 1, nan without supervision).
    """

    OUTPUTS = ("motor_command", "assist_torque", "boost_component", "damping_component", "return_component",
               "inertia_component", "supervision_state", "tripped_monitor", "assist_scale", "winding_temperature")

    def __init__(self, scenario: Scenario) -> None:
        params = scenario.controller_params()
        self.output_mode = params.output
        self.controller = AssistController(params, scenario.vehicle.steering, scenario.timing.dt)
        self._controller_step = self.controller.step
        # the controller file's supervision (eps_sim.control.supervision); None: the law's command as it is
        self.supervisor = Supervisor(params.supervision, scenario.vehicle.steering.motor_resistance,
                                     scenario.timing.dt) if params.supervision is not None else None
        self._two_channels = checks_two_channels(params.supervision)
        # with vehicle-speed signal faults the law reads the speed from that signal (eps_sim.faults)
        self._speed_signal = has_speed_signal_faults(scenario.faults)
        # input slots
        self.torsion_bar_torque = 0.0
        self.torsion_bar_torque_2 = 0.0
        self.vehicle_speed = 0.0
        self.vehicle_speed_signal = 0.0
        self.column_angle = 0.0
        self.column_rate = 0.0
        self.motor_current = 0.0
        self.motor_command = 0.0
        # the supervision's outputs: constant without one (0 normal, no monitor tripped, full assist, no estimate)
        self.supervision_state = self.tripped_monitor = 0.0
        self.assist_scale = 1.0
        self.winding_temperature = math.nan
        self._copy_telemetry()
        if self.supervisor is not None or self._speed_signal:
            self.step = self._step_watched          # type: ignore[method-assign]  (the plain one has no checks)

    def step(self, k: int) -> None:
        """Step k: the assist law on the inputs of step k-1, then its telemetry (a controller with
        supervision or a speed-signal fault steps :meth:`_step_watched` instead)."""
        self.motor_command = self._controller_step(self.torsion_bar_torque, self.vehicle_speed, self.column_angle,
                                                   self.column_rate, self.motor_current)
        self._copy_telemetry()

    def _step_watched(self, k: int) -> None:
        """Step k: the law on the vehicle-speed signal (with speed-signal faults), its command scaled by the
        supervision (if any: None while the start settles), then the telemetries."""
        command = self._controller_step(self.torsion_bar_torque,
                                        self.vehicle_speed_signal if self._speed_signal else self.vehicle_speed,
                                        self.column_angle, self.column_rate, self.motor_current)
        watch = self.supervisor
        if watch is None:
            self.motor_command = command
            self._copy_telemetry()
            return
        self.motor_command = watch.step(command, self.torsion_bar_torque, self.motor_current,
                                        self.torsion_bar_torque_2 if self._two_channels else math.nan)
        self._copy_telemetry()
        self.supervision_state, self.tripped_monitor = watch.state, watch.tripped
        self.assist_scale, self.winding_temperature = watch.assist_scale, watch.winding_temperature

    @property
    def unread_inputs(self) -> tuple[str, ...]:
        """Input slots ``step`` never reads: the torque sensor's second channel without a channel check
        (eps_sim.control.supervision), and the odometry's speed or the vehicle-speed signal (the latter
        with speed-signal faults, eps_sim.faults); the gather leaves them out, the node takes no topic
        for them."""
        return (() if self._two_channels else ("torsion_bar_torque_2",)) + \
            (("vehicle_speed",) if self._speed_signal else ("vehicle_speed_signal",))

    def start_supervision(self) -> None:
        """Before step 1 (the parts in their initial state): the supervision takes the command of step 0
        as the one sent before it, and its telemetry is the step-0 output."""
        watch = self.supervisor
        if watch is not None:
            watch.prime(self.motor_command)
            self._copy_telemetry()
            self.supervision_state, self.tripped_monitor = watch.state, watch.tripped
            self.assist_scale, self.winding_temperature = watch.assist_scale, watch.winding_temperature

    def _copy_telemetry(self) -> None:
        """The assist law's telemetry of its last step, as the part's outputs."""
        law = self.controller
        self.assist_torque = law.assist_torque_column
        self.boost_component = law.boost_component
        self.damping_component = law.damping_component
        self.return_component = law.return_component
        self.inertia_component = law.inertia_component
        self.saturated = law.saturated


class ReplayedCommand(ControllerPart):
    """A given motor current in place of the assist law (eps-sim fit / validate with ``motor_current``
    an input; the controller file must command current): step k sends ``currents[k]`` (the last one
    after the end), which the plant's ideal current loop applies over step k + 1 (eps_sim.fit.replay
    gives the recording one step ahead). The law's telemetry is NaN: no law runs.
    """

    def __init__(self, scenario: Scenario, currents) -> None:
        super().__init__(scenario)
        self.supervisor = None                          # nothing to supervise: the command is the recording's
        if self.output_mode != "current":
            raise ValueError(f"a recorded motor current replaces a controller that commands current "
                             f"(this one commands {self.output_mode})")
        self._currents = tuple(float(i) for i in currents)
        self._last = len(self._currents) - 1
        self.step = self._step_replayed                 # type: ignore[method-assign]
        self._step_replayed(0)

    def _step_replayed(self, k: int) -> None:
        self.motor_command = self._currents[min(k, self._last)]

    def _copy_telemetry(self) -> None:
        self.assist_torque = self.boost_component = self.damping_component = math.nan
        self.return_component = self.inertia_component = math.nan
        self.saturated = False
