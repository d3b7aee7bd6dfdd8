#!/usr/bin/env python3
"""Micro-benchmark: eps_sim.nodes.cdr fixed-layout encode/decode vs rclpy's message conversion.

For each layout the simulator uses, prints microseconds per call of

  encode      layout.encode(sec, nanosec, *values)              -> bytes
  matches     layout.matches(raw)
  decode      layout.decode(raw)                                -> (sec, nanosec, *values)
  try_dec     layout.try_decode(raw)                            (matches + decode)
  ser         rclpy.serialization.serialize_message(msg)
  deser       rclpy.serialization.deserialize_message(raw, T)
  build       constructing the rclpy message from the values (what a node pays per publish)
  publish     publisher.publish(msg)          (conversion + DDS write)
  pub_raw     publisher.handle.publish_raw(raw)

publish/pub_raw are measured without a subscriber unless --subscriber (a separate process with
raw subscriptions to every benchmark topic, so the DDS write really sends).

    python scripts/bench_cdr.py              # default repetitions
    python scripts/bench_cdr.py --quick      # fewer repetitions
    python scripts/bench_cdr.py --alternatives   # also the encoder designs that were rejected
    python scripts/bench_cdr.py --subscriber     # publish to a matched subscriber process
"""
import argparse
import os
import subprocess
import time
import struct
import sys
import timeit

HERE = os.path.dirname(os.path.abspath(__file__))
SRC = os.path.join(os.path.dirname(HERE), "src", "eps_sim")
try:
    import eps_sim.nodes.cdr  # noqa: F401
except ImportError:
    sys.path.insert(0, SRC)

from eps_sim.nodes import cdr, topics  # noqa: E402


def per_call_us(fn, number, repeat=5):
    return min(timeit.repeat(fn, number=number, repeat=repeat)) / number * 1e6


def layouts():
    return [
        ("JointState steering 4j pos+vel+eff",
         cdr.JointStateLayout(topics.STEERING_JOINT_NAMES)),
        ("JointState handwheel 1j pos+vel",
         cdr.JointStateLayout(topics.HANDWHEEL_JOINT, fields=("position", "velocity"))),
        ("JointState assist 5j effort",
         cdr.JointStateLayout(topics.ASSIST_COMPONENTS, fields=("effort",))),
        ("Vector3Stamped", cdr.Vector3StampedLayout(topics.BASE_FRAME)),
        ("WrenchStamped", cdr.WrenchStampedLayout("front_axle")),
        ("TwistStamped", cdr.TwistStampedLayout(topics.BASE_FRAME)),
        ("Imu", cdr.ImuLayout(topics.BASE_FRAME)),
        ("Odometry", cdr.OdometryLayout(topics.ODOM_FRAME, topics.BASE_FRAME)),
        ("TimeReference", cdr.TimeReferenceLayout("", "sim_clock")),
        ("Clock", cdr.ClockLayout()),
    ]


def sample(layout):
    if isinstance(layout, cdr.TimeReferenceLayout):
        return [12, 34]
    return [0.1 * (i + 1) for i in range(len(layout.fields) - 2)]


def alternatives(number):
    """The encoder designs considered, on Vector3Stamped and a 4-joint pos+vel JointState."""
    print("\nencoder designs (us/call):")
    lay = cdr.Vector3StampedLayout(topics.BASE_FRAME)
    tmpl = bytes(lay.template)
    st = struct.Struct("<iI")
    sv = struct.Struct("<3d")
    xoff = 4 + lay.size - 4 - 24      # the 3 doubles are the last 24 bytes
    consts = [c for c in lay._enc_struct.unpack(lay.template) if isinstance(c, bytes)]
    pack = lay._enc_struct.pack

    def template_pack_into(sec, nanosec, x, y, z, tmpl=tmpl, a=st.pack_into, b=sv.pack_into):
        buf = bytearray(tmpl)
        a(buf, 4, sec, nanosec)
        b(buf, xoff, x, y, z)
        return bytes(buf)

    def star_args(sec, nanosec, *v, pack=pack, c0=consts[0], c1=consts[1]):
        return pack(c0, sec, nanosec, c1, *v)

    ref = lay.encode(1, 2, 3.0, 4.0, 5.0)
    assert template_pack_into(1, 2, 3.0, 4.0, 5.0) == ref == star_args(1, 2, 3.0, 4.0, 5.0)
    rows = [
        ("generated fixed-arity fn, one Struct.pack (chosen)", lambda: lay.encode(1, 2, 3.0, 4.0, 5.0)),
        ("*args fn, one Struct.pack", lambda: star_args(1, 2, 3.0, 4.0, 5.0)),
        ("bytearray(template) + 2 pack_into + bytes()", lambda: template_pack_into(1, 2, 3.0, 4.0, 5.0)),
        ("(empty lambda call, harness overhead)", lambda: None),
    ]
    for name, fn in rows:
        print(f"  Vector3Stamped  {name:55s} {per_call_us(fn, number):6.2f}")


def serve_subscriber(domain):
    import rclpy
    rclpy.init(domain_id=domain)
    node = rclpy.create_node("bench_cdr_sub")
    for i, (_, lay) in enumerate(layouts()):
        node.create_subscription(lay.msg_type(), f"/bench_cdr/t{i}", lambda raw: None, 10,
                                 raw=True)
    try:
        rclpy.spin(node)
    except BaseException:
        pass


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--alternatives", action="store_true")
    ap.add_argument("--subscriber", action="store_true")
    ap.add_argument("--serve-subscriber", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    domain = int(os.environ.get("BENCH_DOMAIN_ID", "77"))
    if args.serve_subscriber:
        serve_subscriber(domain)
        return
    sub = None
    if args.subscriber:
        sub = subprocess.Popen([sys.executable, os.path.abspath(__file__), "--serve-subscriber"])
    fast_n = 20_000 if args.quick else 200_000
    slow_n = 2_000 if args.quick else 20_000

    import rclpy
    from rclpy.serialization import deserialize_message, serialize_message

    rclpy.init(domain_id=domain)
    node = rclpy.create_node("bench_cdr")
    sys.path.insert(0, os.path.join(os.path.dirname(HERE), "test"))
    from test_cdr import build_msg  # the test's "same content as encode" rclpy message builder

    print(f"{'us per call':36s} {'encode':>7s} {'matches':>7s} {'decode':>7s} {'try_dec':>7s} |"
          f" {'ser':>7s} {'deser':>7s} {'build':>7s} {'publish':>7s} {'pub_raw':>7s}   bytes")
    try:
        for i, (name, lay) in enumerate(layouts()):
            vals = sample(lay)
            T = lay.msg_type()
            raw = lay.encode(1, 2, *vals)
            msg = build_msg(lay, 1, 2, vals)
            assert lay.matches(serialize_message(msg)) and lay.decode(serialize_message(msg)) == (1, 2, *vals)
            pub = node.create_publisher(T, f"/bench_cdr/t{i}", 10)
            if sub is not None:
                deadline = time.monotonic() + 10.0
                while pub.get_subscription_count() < 1 and time.monotonic() < deadline:
                    time.sleep(0.02)
                if pub.get_subscription_count() < 1:
                    print(f"warning: no subscriber matched /bench_cdr/t{i}")
            enc = lay.encode
            r = [
                per_call_us(lambda: enc(1, 2, *vals), fast_n),
                per_call_us(lambda: lay.matches(raw), fast_n),
                per_call_us(lambda: lay.decode(raw), fast_n),
                per_call_us(lambda: lay.try_decode(raw), fast_n),
                per_call_us(lambda: serialize_message(msg), slow_n),
                per_call_us(lambda: deserialize_message(raw, T), slow_n),
                per_call_us(lambda: build_msg(lay, 1, 2, vals), slow_n),
                per_call_us(lambda: pub.publish(msg), slow_n),
                per_call_us(lambda: pub.handle.publish_raw(raw), slow_n),
            ]
            print(f"{name:36s} " + " ".join(f"{x:7.2f}" for x in r[:4]) + " | "
                  + " ".join(f"{x:7.1f}" for x in r[4:]) + f"   {lay.size}")
            node.destroy_publisher(pub)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        if sub is not None:
            sub.terminate()
            sub.wait(timeout=10)
    print(f"(empty lambda call overhead, included above: {per_call_us(lambda: None, fast_n):.2f} us)")
    if args.alternatives:
        alternatives(fast_n)


if __name__ == "__main__":
    main()
