#!/usr/bin/env python3
"""A foreign publisher, as a user meets one: a leftover node of an earlier run, a second terminal.

    foreign_publisher.py motor same|ahead|offgrid|nan|far   # /eps/motor_command on each /clock k
    foreign_publisher.py clock                               # a second /clock publisher
    foreign_publisher.py slip same                           # /vehicle/slip on each /clock k

``motor``: well-formed sensor_msgs/JointState ``assist_motor`` commands, stamped k*dt on each
``/clock k`` (``same``), (k+3)*dt (``ahead``), k*dt + 1 ns (``offgrid``), k*dt with a NaN current
(``nan``), or 10^6 steps ahead (``far``). ``clock``: its own ticks 0, 1, 2, ... every 2 ms.
``slip``: sensor_msgs/JointState on ``/vehicle/slip`` (a topic only the recorder reads), as
``motor``; on its first answer to a /clock it prints ``foreign publisher answered /clock``.
Only rclpy and message packages, like a user's node.
"""
import math
import sys

import rclpy
import rclpy.executors
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

DT_NS = 1_000_000


class Foreign(Node):
    def __init__(self, kind: str, mode: str):
        super().__init__("foreign_" + kind)
        self.mode = mode
        if kind == "clock":
            self.pub = self.create_publisher(Clock, "/clock", 10)
            self.k = 0
            self.create_timer(0.002, self.tick)
        else:
            self.slip = kind == "slip"
            self.published = False
            self.pub = (self.create_publisher(JointState, "/vehicle/slip", 1000) if self.slip
                        else self.create_publisher(JointState, "/eps/motor_command", 1000))
            self.create_subscription(Clock, "/clock", self.on_clock,
                                     QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT))

    def tick(self):
        msg = Clock()
        msg.clock.sec, msg.clock.nanosec = divmod(self.k * 7 * DT_NS, 10**9)
        self.k += 1
        self.pub.publish(msg)

    def on_clock(self, clock: Clock):
        ns = clock.clock.sec * 10**9 + clock.clock.nanosec
        shift = {"ahead": 3 * DT_NS, "offgrid": 1, "far": 10**6 * DT_NS}.get(self.mode, 0)
        if self.slip:
            msg = JointState()
            msg.header.frame_id = "base_link"
            msg.name = ["front_slip_angle", "rear_slip_angle", "sideslip_angle"]
            msg.position = [0.5, 0.0, 0.0]
        else:
            msg = JointState()
            msg.name = ["assist_motor"]
            msg.effort = [math.nan if self.mode == "nan" else 30.0]
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ns + shift, 10**9)
        self.pub.publish(msg)
        if not self.published:
            print("foreign publisher answered /clock", flush=True)   # it had joined the run
            self.published = True


def main():
    rclpy.init()
    node = Foreign(sys.argv[1], sys.argv[2] if len(sys.argv) > 2 else "")
    print("foreign publisher up", flush=True)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        pass
    finally:
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
