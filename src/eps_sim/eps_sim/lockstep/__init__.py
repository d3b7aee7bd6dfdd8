"""Lean lockstep transport for eps_sim's rclpy nodes (see protocol.py for the contract).

* :mod:`.protocol`    -- step/stamp arithmetic, stamping rule, QoS profiles, barrier bookkeeping
* :mod:`.loop`        -- :class:`LeanLoop`, the executor replacement (one wait set, drain, no Tasks)
* :mod:`.participant` -- :class:`LockstepParticipant`, inputs buffered by step, ``compute(k, inputs)``
* :mod:`.coordinator` -- :class:`Coordinator`, sim_clock's barrier, pause/resume/step, free-run

ROS-facing only: nothing here imports the simulator's physics.
"""
from .protocol import (  # noqa: F401
    CLOCK_TOPIC, DEFAULT_DT_NS, NS_PER_S, OffGridError, RequiredTopics, StepGrid,
    input_step, is_due, ns_to_stamp, ns_to_step, stamp_to_ns, stamp_to_step,
    step_to_ns, step_to_stamp,
)
from .loop import LeanLoop, StopReason  # noqa: F401
from .participant import InputSpec, LockstepParticipant, LockstepPublisher  # noqa: F401
from .coordinator import Coordinator, DiscoveryTimeout, LockstepTimeout, TimeoutReport  # noqa: F401
