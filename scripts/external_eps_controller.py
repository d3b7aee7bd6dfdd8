#!/usr/bin/env python3
"""An external EPS controller for eps_sim that uses only rclpy and standard messages.

It replaces the built-in eps_controller node: it reads the torsion-bar torque from
/steering/joint_states (effort of the "column" joint) and commands a motor current on
/eps/motor_command (sensor_msgs/JointState, name ["assist_motor"], effort [A]), following the
lockstep's stamping rule:

* on /clock 0 it publishes its initial output stamped 0 (again on every repeated /clock 0:
  sim_clock repeats tick 0 until every participant has answered);
* for step k >= 1 it waits until it has both /clock k and the joint states stamped k-1, then
  publishes the command computed from them, stamped k;
* on a repeated /clock k (sim_clock repeats a tick whose step stays incomplete: a sample was lost
  on its way) it publishes its last two commands again, unchanged, and computes nothing.

Nothing else is needed to join the lockstep: list /eps/motor_command in sim_clock's
``required_topics`` (it is there by default) and do not start the built-in eps_controller.
It stops when sim_clock ends the run (a diagnostic_msgs/DiagnosticStatus on /sim_clock/end_of_run),
as the built-in nodes do. Its topic names are relative, like the simulator's: with
``-r __ns:=/car1`` it joins a simulator run with ``eps-sim run --namespace /car1``.

    python3 scripts/external_eps_controller.py --ros-args -p assist_gain:=3.0
"""
import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from diagnostic_msgs.msg import DiagnosticStatus
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

NS = 1_000_000_000
# reliable + transient-local; a history of 1000: the recorder may read up to 200 steps behind, and a
# KEEP_LAST writer drops what a slower reader has not received yet once its history is full
QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)


class ExternalEpsController(Node):
    """Proportional assist: i = clamp(gain * torsion-bar torque / assist_torque_per_amp)."""

    def __init__(self):
        super().__init__("external_eps_controller",
                         parameter_overrides=[Parameter("use_sim_time", value=True)])
        self.gain = self.declare_parameter("assist_gain", 3.0).value           # column assist / driver torque
        self.torque_per_amp = self.declare_parameter("assist_torque_per_amp", 0.6).value  # G_a*K_a [N*m/A]
        self.max_current = self.declare_parameter("max_current", 60.0).value   # [A]
        self.dt_ns = int(self.declare_parameter("dt", 0.001).value * 1e9)      # lockstep step [s]
        self.pub = self.create_publisher(JointState, "eps/motor_command", QOS)
        self.create_subscription(Clock, "clock", self.on_clock, QOS)
        self.create_subscription(JointState, "steering/joint_states", self.on_joints, QOS)
        self.create_subscription(DiagnosticStatus, "sim_clock/end_of_run", self.on_end_of_run, QoSProfile(
            depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL))
        self.ended = False
        self.tick = -1          # newest /clock step seen
        self.next_step = 0      # the step this controller computes next
        self.joints = {}        # step -> torsion-bar torque of that step
        self.step0 = None
        self.recent = []        # the last two commands published (re-sent on a repeated tick)

    def step_of(self, stamp) -> int:
        return (stamp.sec * NS + stamp.nanosec) // self.dt_ns

    def on_clock(self, msg: Clock):
        k = self.step_of(msg.clock)
        if k == 0 and self.step0 is not None:
            self.pub.publish(self.step0)  # handshake: repeat the step-0 answer
        elif 0 < k <= self.tick:
            for out in self.recent:       # repair: what may have been lost, again
                self.pub.publish(out)
        self.tick = max(self.tick, k)
        self.try_compute()

    def on_joints(self, msg: JointState):
        if "column" not in msg.name or len(msg.effort) != len(msg.name):
            return  # not what we expect: ignore it
        step = self.step_of(msg.header.stamp)
        if step >= self.next_step - 1:  # re-sent copies of used steps are ignored
            self.joints[step] = msg.effort[msg.name.index("column")]  # the column's effort: torsion-bar torque
        self.try_compute()

    def on_end_of_run(self, msg: DiagnosticStatus):
        if self.tick >= 0:                # (before the first tick it is the end of an earlier run)
            self.get_logger().info(f"sim_clock ended the run: {msg.message}")
            self.ended = True

    def try_compute(self):
        while self.tick >= self.next_step:
            k = self.next_step
            if k == 0:
                current = 0.0
            elif k - 1 in self.joints:
                torsion = self.joints.pop(k - 1)
                current = self.gain * torsion / self.torque_per_amp
                current = max(-self.max_current, min(self.max_current, current))
            else:
                return  # inputs of step k-1 not here yet
            out = JointState(name=["assist_motor"], effort=[current])
            out.header.stamp.sec, out.header.stamp.nanosec = divmod(k * self.dt_ns, NS)
            self.pub.publish(out)
            if k == 0:
                self.step0 = out
            self.recent = self.recent[-1:] + [out]
            self.next_step = k + 1


def main(args=None):
    rclpy.init(args=args)
    node = ExternalEpsController()
    # rclpy's events executor (rclpy.experimental, Jazzy): a third less time a step than rclpy.spin_once,
    # which adds the node to the global executor and removes it again on every call (README, "Speed")
    executor = EventsExecutor()
    executor.add_node(node)
    try:
        while rclpy.ok() and not node.ended:
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
