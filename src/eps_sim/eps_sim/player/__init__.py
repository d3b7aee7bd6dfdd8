"""The bag player: replay a rosbag2 (MCAP) bag into live nodes, freely or in lockstep.

``bag_player BAG [options]`` / ``eps-sim replay BAG [options]``.  Messages are published as the
recorded CDR bytes with the QoS the recorded publishers offered (:mod:`.qos`; eps_sim's lockstep
writers record as reliable + transient_local).  Options (:class:`ReplayOptions`): rate factor,
start offset, duration, loop, topic selection (include list, regex, exclude list/regex),
remapping ``old:=new``, lockstep, own clock.

**Who owns the clock** -- the lockstep contract allows exactly one /clock publisher:

* **free replay** (default): the *player* owns ``/clock``; before the messages of each bag log
  time ``t`` it publishes ``/clock t``, paced on the wall clock at ``rate`` x real time
  (``rate`` 0 / ``max``: as fast as possible -- no flow control: a reader that cannot keep up
  loses samples once its queue is full; use lockstep for that).  A ``/clock`` recorded in the
  bag is not replayed (``--no-clock``: no /clock at all, the bag's is replayed if selected).
* **lockstep** (``--lockstep``): a live *sim_clock* owns ``/clock``; the player is a lockstep
  participant like driver_input.  On ``/clock k`` it publishes the bag's messages of step k
  (bag log time in ``(base+(k-1)dt, base+k*dt]``, ``base`` = bag start + start offset rounded up
  to the grid; header stamps shifted to ``k*dt`` when ``base != 0``), and on every repeated
  ``/clock 0`` the same step-0 bytes again (handshake).  Within a step the topics go out in a
  fixed order (``--topics`` order, then by name); the last one (printed at start,
  :attr:`ReplayPlan.last_topic`) is what sim_clock lists in ``required_topics``.  The player
  then never runs ahead of the live nodes, and a re-simulation from recorded inputs gives the
  original run's values exactly (tested).  It keeps running after the bag is exhausted (sim_clock
  ends the run; make the scenario no longer than the bag, or sim_clock times out on the
  player's topic).
* **own clock** (``--lockstep --own-clock --required /topic ...``): the *player* is the lockstep
  clock (a :class:`~eps_sim.lockstep.Coordinator` on its node, i.e. exactly sim_clock's
  barrier, timeouts and ``~/pause``/``~/resume``/``~/step`` services): it publishes the bag's step
  k, then ``/clock k``, and waits until every required topic has arrived stamped k before step
  k+1; step 0 is repeated until the handshake completes.  For feeding recorded sensor topics to
  a controller under test as fast as it can keep up, without sim_clock.  It exits 0 after the
  bag's last step, 3 on a lockstep timeout.

Python API: ``build_plan(ReplayOptions(bag=..., ...))`` -> :class:`ReplayPlan` (validated, no
ROS); ``BagPlayer(node, loop, plan).run()`` on a :class:`~eps_sim.lockstep.LeanLoop`.
"""
from .plan import (  # noqa: F401
    PlayerError, ReplayOptions, ReplayPlan, ReplayTopic, build_plan, parse_remap, shift_stamp,
)
from .cli import add_replay_parser, build_arg_parser, coerce_options  # noqa: F401


def __getattr__(name):          # rclpy-dependent parts on demand (plan/cli import no rclpy)
    if name == "BagPlayer":
        from .core import BagPlayer
        return BagPlayer
    if name in ("main", "run_player", "BagPlayerNode"):
        from . import node
        return getattr(node, name)
    raise AttributeError(name)
