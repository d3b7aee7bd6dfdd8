"""Testing your node (README): the external controller example, tested with eps_sim's toolkit only.

Nothing here is project-internal: the fixtures come from the `eps_sim` pytest plugin that
`pip install` registers, the assertions from eps_sim.testing.signals.
"""
import subprocess
import sys
from pathlib import Path

from geometry_msgs.msg import TwistStamped
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState

from eps_sim.testing.domains import domain_env
from eps_sim.testing.signals import assert_settles, assert_within_band, settle_value

CONTROLLER = Path(__file__).resolve().parents[1] / "scripts" / "external_eps_controller.py"
SCENARIO = Path(__file__).resolve().parent / "data" / "short_step.yaml"   # 1 s step steer at 80 km/h


def test_my_controller_steers_the_car(ros_context, sim_nodes, sim_clock, topic_capture):
    # the simulator without its EPS controller; my controller runs as its own process instead
    sim_nodes(SCENARIO, names=("driver_input", "steering_plant", "vehicle_body"))
    env = domain_env(ros_context.get_domain_id())
    mine = subprocess.Popen([sys.executable, str(CONTROLLER), "--ros-args", "-p", "assist_gain:=3.0"], env=env)
    try:
        for msg_type, topic in [(TwistStamped, "/driver/speed_command"), (JointState, "/eps/motor_command"),
                                (JointState, "/steering/joint_states"), (Odometry, "/vehicle/odom")]:
            sim_clock.watch(msg_type, topic)          # the lockstep waits for every participant
        capture = topic_capture([(Odometry, "/vehicle/odom"), (JointState, "/steering/joint_states"),
                                 (JointState, "/eps/motor_command")])
        sim_clock.wait_for_subscribers(timeout_s=60)
        sim_clock.advance(1001)                        # ticks 0..1000: 1 s of sim time, one 1 ms step at a time
        sim_clock.catch_up(capture)                    # the capture holds step 1000 too

        t = [ns * 1e-9 for ns in capture.stamps("/vehicle/odom")]
        yaw_rate = capture.values("/vehicle/odom", lambda m: m.twist.twist.angular.z)
        torsion = capture.values("/steering/joint_states", lambda m: m.effort[1])
        current = capture.values("/eps/motor_command", lambda m: m.effort[0])
        assert len(t) == 1001                         # steps 0..1000, none lost
        assert_settles(t, yaw_rate, 0.18, tol=0.02, window_s=0.1)    # the car turns left at ~10 deg/s
        assert_within_band(t, current, 0.0, 60.0)     # assist in the steering direction, within limits
        assert settle_value(t, current, 0.1) > 1.0    # and it really assists
        assert_within_band(t, torsion, -1.0, 25.0)    # the driver's torque stays bounded
    finally:
        mine.terminate()
        mine.wait(timeout=10)
