#!/usr/bin/env python3
"""Benchmark eps_sim's lean lockstep transport (eps_sim.lockstep) against the bare-rclpy floor.

Same experiment as shared/bench/lockstep_skeleton.py -- a coordinator publishes /clock tick k and
waits for N participants (separate processes) to answer with one message stamped k -- but with
eps_sim.lockstep's Coordinator / LockstepParticipant / LeanLoop, in two variants:

  ack       each participant answers every tick with one Vector3Stamped (the skeleton's
            experiment);
  mesh      each participant also subscribes to every other participant's output and computes
            step k from their outputs stamped k-1 (x_i(k) = (sum_j!=i (j+2) x_j(k-1) + i + 1) mod
            P), as a real simulator does; the final values are checked against a local replay
            (determinism);
  mesh-raw  mesh with InputSpec(raw=True): inputs taken serialized, x decoded with struct;

plus, unless --no-recorder, a raw-subscription "recorder" process taking /clock and every output
topic on passive subscriptions drained every --recorder-poll-ms (the barrier does not wait for
it during the run; it is a step-0-only required topic, /recorder/ready, so that the run starts
only once it is matched; it must not lose anything: checked).

    python scripts/bench_transport.py                       # 4 participants, 2000 steps, both
    python scripts/bench_transport.py --variant mesh --participants 5 --steps 5000
    python scripts/bench_transport.py --skeleton            # also run the skeleton for reference
    python scripts/bench_transport.py --variant all --repeat 5

Prints us/step, the real-time factor at dt = 1 ms, the CPU time of all processes per step and
wake-ups per step.  The machine is shared: use --repeat and compare medians.  Environment
switches for A/B runs: EPS_SIM_SCHED_BATCH=1 (SCHED_BATCH, see lockstep/loop.py),
EPS_SIM_LOCKSTEP_PASSIVE=0 (every sample wakes its reader).
"""
import argparse
import os
import re
import struct
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
SRC = os.path.join(os.path.dirname(HERE), "src", "eps_sim")
SKELETON_CANDIDATES = [
    os.path.join(os.path.dirname(os.path.dirname(HERE)), "shared", "bench", "lockstep_skeleton.py"),
    "/work/shared/bench/lockstep_skeleton.py",
]
MOD = 1_000_003
READY_TOPIC = "/recorder/ready"
_D = struct.Struct("<d")


def _import_path():
    try:
        import eps_sim.lockstep  # noqa: F401
    except ImportError:
        sys.path.insert(0, SRC)


def _pin(cpus):
    """The CPU set travels as EPS_SIM_CPUS: LeanLoop pins all threads of the process."""
    if cpus:
        os.environ["EPS_SIM_CPUS"] = cpus


# ----------------------------------------------------------------------------- participant
def vector3_x(raw):
    """x of a serialized geometry_msgs/Vector3Stamped (CDR LE), without deserializing."""
    n = int.from_bytes(raw[12:16], "little")          # frame_id length incl. NUL
    off = 8 + 4 + n                                     # payload offset after the string
    off = (off + 7) & ~7                                # doubles are 8-aligned (XCDR1)
    return _D.unpack_from(raw, 4 + off)[0]


def serve_participant(name, names, variant, steps, domain, cpus):
    _pin(cpus)
    _import_path()
    import rclpy
    from geometry_msgs.msg import Vector3Stamped
    from eps_sim.lockstep import InputSpec, LeanLoop, LockstepParticipant

    rclpy.init(domain_id=domain)
    node = rclpy.create_node(name)
    loop = LeanLoop(node)
    me = names.index(name)
    others = [n for n in names if n != name] if variant in ("mesh", "mesh-raw") else []
    raw = variant == "mesh-raw"
    inputs = [InputSpec(Vector3Stamped, f"/{n}/out", raw=raw) for n in others]
    weights = [names.index(n) + 2 for n in others]
    msg = Vector3Stamped()
    state = {"x": 0, "cpu0": 0.0}

    def compute(k, values):
        if k == 1:
            state["cpu0"] = time.process_time()
        if k == 0 or not values:
            x = 0 if k == 0 else k % MOD
        else:
            s = 0
            if raw:
                for w, m in zip(weights, values):
                    s += w * int(vector3_x(m))
            else:
                for w, m in zip(weights, values):
                    s += w * int(m.vector.x)
            x = (s + me + 1) % MOD
        state["x"] = x
        msg.vector.x = float(x)
        pub.publish(msg)
        if k >= steps:
            loop.stop()

    part = LockstepParticipant(node, loop, inputs, compute)
    pub = part.create_publisher(Vector3Stamped, f"/{name}/out")
    reason = loop.spin()
    cpu = time.process_time() - state["cpu0"]
    r = part.rejected
    print(f"PARTICIPANT {name} k={part.k} x={state['x']} rejected={sum(r.values())} "
          f"wakes={loop.wakes} cpu={cpu:.4f} reason={reason}", flush=True)
    # linger so that the last sample is delivered before the process (and its writer) goes
    loop.spin(timeout_s=0.5)
    loop.close()
    node.destroy_node()
    rclpy.try_shutdown()


# ----------------------------------------------------------------------------- recorder
def serve_recorder(names, steps, domain, cpus, poll_ms):
    _pin(cpus)
    _import_path()
    import rclpy
    from geometry_msgs.msg import Vector3Stamped
    from rosgraph_msgs.msg import Clock
    from eps_sim.lockstep import LeanLoop, protocol
    from eps_sim.wire import peek_stamp_ns

    rclpy.init(domain_id=domain)
    node = rclpy.create_node("recorder")
    loop = LeanLoop(node)
    store = []                                   # (topic index, raw bytes)
    counts = [0] * (len(names) + 1)
    last_ns = steps * 1_000_000
    done = {"outputs": 0}

    cpu0 = [0.0]

    # Start-up gate: the recorder is not waited for during the run, but sim_clock must not
    # start before it is matched on every topic.  It answers /clock 0 on READY_TOPIC (required
    # by sim_clock with a period longer than the run, i.e. at step 0 only) once all its
    # subscriptions have a publisher; the handshake repeats /clock 0 until it has.
    ready_pub = node.create_publisher(Vector3Stamped, READY_TOPIC, protocol.qos_lockstep_writer())
    ready_msg = Vector3Stamped()
    subs = []

    def make(i):
        append = store.append

        def cb(raw):
            append((i, raw))
            counts[i] += 1
            if i == 0:
                if counts[0] == 2:
                    cpu0[0] = time.process_time()
                if peek_stamp_ns(raw) == 0 and all(s.get_publisher_count() for s in subs):
                    ready_pub.publish(ready_msg)
            if i and peek_stamp_ns(raw) == last_ns:
                done["outputs"] += 1
                if done["outputs"] == len(names):
                    loop.stop()
        return cb

    qos = protocol.qos_recorder_reader()
    # poll_ms > 0: passive subscriptions drained every poll_ms (a handful of wake-ups per
    # step saved); 0: every sample wakes the recorder
    passive = poll_ms > 0
    subs.append(loop.add_subscription(node, Clock, "/clock", make(0), qos, raw=True,
                                      passive=passive))
    for i, n in enumerate(names, 1):
        subs.append(loop.add_subscription(node, Vector3Stamped, f"/{n}/out", make(i), qos,
                                          raw=True, passive=passive))
    if passive:
        loop.add_periodic(poll_ms / 1000.0, lambda: None)
    reason = loop.spin(timeout_s=steps * 0.02 + 60)
    cpu = time.process_time() - cpu0[0]
    # verify: every output topic has every step 0..steps exactly once
    seen = [set() for _ in counts]
    for i, raw in store:
        seen[i].add(peek_stamp_ns(raw) // 1_000_000)
    complete = all(len(seen[i]) == steps + 1 for i in range(len(counts)))
    print(f"RECORDER messages={len(store)} clock={counts[0]} complete={complete} "
          f"wakes={loop.wakes} cpu={cpu:.4f} reason={reason}", flush=True)
    loop.close()
    node.destroy_node()
    rclpy.try_shutdown()


# ----------------------------------------------------------------------------- coordinator
def serve_coordinator(names, steps, domain, cpus, recorder):
    _pin(cpus)
    _import_path()
    import rclpy
    from eps_sim.lockstep import Coordinator, LeanLoop

    rclpy.init(domain_id=domain)
    node = rclpy.create_node("sim_clock")
    loop = LeanLoop(node)
    cpu0 = [0.0]

    def on_step(k):
        if k == 0:
            cpu0[0] = time.process_time()
    required = [f"/{n}/out" for n in names]
    if recorder:                  # step 0 only: the recorder's start-up gate
        required.append(f"{READY_TOPIC}:{steps + 1}")
    coord = Coordinator(node, loop, required, max_steps=steps,
                        timeout_s=10.0, discovery_timeout_s=60.0, on_step=on_step,
                        types={t.split(":")[0]: "geometry_msgs/msg/Vector3Stamped"
                               for t in required})
    reason = loop.spin()
    cpu = time.process_time() - cpu0[0]
    st = coord.stats()
    print(f"COORDINATOR state={st['state']} us_per_step={st.get('us_per_step', 0):.3f} "
          f"rtf={st.get('rtf', 0):.4f} rejected={coord.required.total_rejected()} "
          f"wakes={loop.wakes} cpu={cpu:.4f} reason={reason}", flush=True)
    loop.close()
    node.destroy_node()
    rclpy.try_shutdown()


def expected_mesh(n, steps):
    x = [0] * n
    for _k in range(1, steps + 1):
        x = [(sum((j + 2) * x[j] for j in range(n) if j != i) + i + 1) % MOD for i in range(n)]
    return x


def run_variant(variant, n, steps, recorder, domain, pin, poll_ms=2.0):
    names = [f"p{i}" for i in range(1, n + 1)]
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    os.environ.update(env)
    if pin == "auto":             # one CPU per process, round-robin (sim_clock first)
        pin = ";".join(str(c) for c in range(os.cpu_count() or 1))
    cpus = pin.split(";") if pin else []

    def cpu_for(i):
        return cpus[i % len(cpus)] if cpus else ""

    procs = []
    for i, name in enumerate(names):
        procs.append(subprocess.Popen(
            [sys.executable, __file__, "--serve-participant", name, ",".join(names), variant,
             str(steps), str(domain), cpu_for(i + 1)], env=env, stdout=subprocess.PIPE, text=True))
    if recorder:
        procs.append(subprocess.Popen(
            [sys.executable, __file__, "--serve-recorder", ",".join(names), str(steps),
             str(domain), cpu_for(n + 1), str(poll_ms)], env=env, stdout=subprocess.PIPE,
            text=True))
    procs.append(subprocess.Popen(
        [sys.executable, __file__, "--serve-coordinator", ",".join(names), str(steps),
         str(domain), cpu_for(0), "1" if recorder else "0"], env=env, stdout=subprocess.PIPE,
        text=True))
    outs = []
    for p in procs:
        try:
            out, _ = p.communicate(timeout=steps * 0.02 + 90)
        except subprocess.TimeoutExpired:
            p.kill()
            out, _ = p.communicate()
        outs.append(out or "")
    text = "".join(outs)
    problems = []
    m = re.search(r"COORDINATOR state=(\S+) us_per_step=([\d.]+) rtf=([\d.]+) rejected=(\d+)",
                  text)
    if not m or m.group(1) != "done":
        problems.append("coordinator did not finish: " + (m.group(0) if m else "no report"))
        st = {"us_per_step": float("nan"), "rtf": float("nan")}
    else:
        st = {"us_per_step": float(m.group(2)), "rtf": float(m.group(3))}
        if int(m.group(4)):
            problems.append(f"coordinator rejected {m.group(4)} samples")
    cpu = sum(float(c) for c in re.findall(r"cpu=([\d.]+)", text))
    pw = [int(w) for w in re.findall(r"PARTICIPANT \S+ .*?wakes=(\d+)", text)]
    cw = re.findall(r"COORDINATOR .*?wakes=(\d+)", text)
    st["wakes"] = (sum(pw) / max(len(pw), 1) / steps, int(cw[0]) / steps if cw else float("nan"))
    xs = {m.group(1): int(m.group(2)) for m in re.finditer(r"PARTICIPANT (\S+) k=\d+ x=(\d+)", text)}
    if len(xs) != n:
        problems.append(f"only {len(xs)}/{n} participants reported")
    elif variant in ("mesh", "mesh-raw"):
        want = expected_mesh(n, steps)
        got = [xs[f"p{i}"] for i in range(1, n + 1)]
        if got != want:
            problems.append(f"mesh values {got} != replay {want}")
    rej = sum(int(v) for v in re.findall(r"rejected=(\d+)", text))
    if rej:
        problems.append(f"{rej} samples rejected")
    if recorder:
        m = re.search(r"RECORDER messages=(\d+) clock=(\d+) complete=(\w+)", text)
        if not m or m.group(3) != "True":
            problems.append(f"recorder incomplete: {m.group(0) if m else 'no report'}")
    return st, cpu, problems, text


def run_skeleton(n, steps):
    for path in SKELETON_CANDIDATES:
        if os.path.exists(path):
            out = subprocess.run([sys.executable, path, "--participants", str(n), "--steps",
                                  str(steps)], capture_output=True, text=True, timeout=600)
            m = re.search(r"(\d+) us/step, RTF at 1 kHz = ([\d.]+)", out.stdout)
            return (float(m.group(1)), float(m.group(2))) if m else None
    return None


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--participants", type=int, default=4)
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--variant", choices=["ack", "mesh", "mesh-raw", "both", "all"],
                    default="both", help="both = ack + mesh; all = ack + mesh + mesh-raw "
                    "(mesh with raw=True inputs decoded with struct)")
    ap.add_argument("--no-recorder", action="store_true")
    ap.add_argument("--repeat", type=int, default=1, help="runs per variant (best and median)")
    ap.add_argument("--skeleton", action="store_true", help="also run the skeleton (floor)")
    ap.add_argument("--pin", default="", help="CPU sets, ';'-separated, assigned round-robin to "
                    "sim_clock, p1..pN, recorder (e.g. '0;1' or '0,1'), passed as EPS_SIM_CPUS "
                    "(LeanLoop pins every thread); 'auto' = one CPU each, round-robin; "
                    "default: no pinning")
    ap.add_argument("--domain", type=int, default=os.getpid() % 97 + 1,
                    help="ROS domain id (default: derived from the pid, to stay off others' graphs)")
    ap.add_argument("--verbose", action="store_true")
    ap.add_argument("--serve-participant", nargs=6, help=argparse.SUPPRESS)
    ap.add_argument("--recorder-poll-ms", type=float, default=2.0,
                    help="recorder drains passive subscriptions every N ms (0: wake per sample)")
    ap.add_argument("--serve-recorder", nargs=5, help=argparse.SUPPRESS)
    ap.add_argument("--serve-coordinator", nargs=5, help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.serve_participant:
        name, names, variant, steps, domain, cpus = a.serve_participant
        if os.environ.get("BENCH_PROFILE") == name:       # developer aid: cProfile one process
            import cProfile
            import pstats
            prof = cProfile.Profile()
            prof.enable()
            try:
                serve_participant(name, names.split(","), variant, int(steps), int(domain), cpus)
            finally:
                prof.disable()
                pstats.Stats(prof, stream=sys.stderr).sort_stats("tottime").print_stats(25)
            return 0
        return serve_participant(name, names.split(","), variant, int(steps), int(domain), cpus)
    if a.serve_coordinator:
        names, steps, domain, cpus, recorder = a.serve_coordinator
        return serve_coordinator(names.split(","), int(steps), int(domain), cpus, recorder == "1")
    if a.serve_recorder:
        names, steps, domain, cpus, poll_ms = a.serve_recorder
        return serve_recorder(names.split(","), int(steps), int(domain), cpus, float(poll_ms))

    variants = {"both": ["ack", "mesh"], "all": ["ack", "mesh", "mesh-raw"]}.get(a.variant,
                                                                             [a.variant])
    rec = not a.no_recorder
    print(f"eps_sim.lockstep transport: {a.participants} participant processes, {a.steps} steps, "
          f"recorder={'yes' if rec else 'no'}, pin={a.pin or 'none'}, {os.cpu_count()} CPUs")
    failed = False
    for v in variants:
        runs = []
        for r in range(a.repeat):
            domain = (a.domain + len(runs) + 7 * variants.index(v) - 1) % 100 + 1
            st, cpu, problems, text = run_variant(v, a.participants, a.steps, rec, domain, a.pin,
                                                  a.recorder_poll_ms)
            if a.verbose:
                print(text.rstrip())
            runs.append((st["us_per_step"], st["rtf"], cpu / a.steps * 1e6, problems,
                         st.get("wakes", (float("nan"),) * 2)))
            if problems:
                failed = True
                print(f"  {v}: PROBLEMS: {'; '.join(problems)}")
        runs.sort()
        best, med = runs[0], runs[len(runs) // 2]
        print(f"  {v:8s}: {best[0]:6.0f} us/step  RTF at 1 kHz = {best[1]:5.2f}   "
              f"(median of {len(runs)}: {med[0]:.0f} us/step, RTF {med[1]:.2f}; "
              f"CPU all processes {med[2]:.0f} us/step; wake-ups/step: participant "
              f"{med[4][0]:.2f}, sim_clock {med[4][1]:.2f})"
              + ("" if not best[3] else "  [see problems]"))
    if a.skeleton:
        sk = run_skeleton(a.participants, a.steps)
        if sk:
            print(f"  skeleton (rclpy default executor, ack, no recorder): {sk[0]:6.0f} us/step  "
                  f"RTF at 1 kHz = {sk[1]:5.2f}")
        else:
            print("  skeleton: not found / failed")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
