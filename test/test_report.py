"""eps_sim.report: seed 000 Fig. 1 analytic values, the verdict rules, and the quick report through
the ROS nodes (recorded bags) naming every figure with a verdict per claim."""
from __future__ import annotations

import json
import math
import re
import subprocess
import sys

import numpy as np
import pytest

from eps_sim import paths
from eps_sim.params import load_vehicle
from eps_sim.report import CLAIMS, fig1_analytic
from eps_sim.report.claims import judge
from eps_sim.report.runs import speed_table

VERDICTS = ("holds", "holds, but not much", "does not hold", "mixed")


def test_fig1_analytic_values_of_the_seed000_car():
    a = fig1_analytic(load_vehicle(paths.config_dir() / "vehicles" / "seed000_luo2020.yaml"))
    assert a.understeer_gradient_rad_per_mps2 == pytest.approx(0.0008, rel=1e-12)     # 000 eq. 18
    assert a.understeer_gradient_deg_per_g == pytest.approx(0.44952, abs=5e-6)
    assert a.peak_speed_mps == pytest.approx(math.sqrt(2.5 / 0.0008), rel=1e-12)
    assert round(a.peak_speed_mps, 2) == 55.90 and round(a.peak_gain_1_s, 2) == 11.18
    assert a.peak_gain_1_s == pytest.approx(a.gain(a.peak_speed_mps), rel=1e-12)
    u = np.linspace(1.0, 120.0, 2000)
    assert float(np.max(a.gain(u))) <= a.peak_gain_1_s + 1e-12                          # it is the maximum
    assert a.gain(20.0) == pytest.approx(20.0 / (2.5 + 0.0008 * 400.0), rel=1e-12)       # eq. 20


def test_verdict_rules():
    weaker = next(c for c in CLAIMS if c.figure == 3)
    stronger = next(c for c in CLAIMS if c.figure == 7)
    assert judge(weaker, 0.5, 0.6, None)[0] == "holds"
    assert judge(weaker, 0.9, 0.92, None)[0] == "holds, but not much"
    assert judge(weaker, 1.1, 1.05, None)[0] == "does not hold"
    assert judge(stronger, 0.93, 0.94, 1.07)[0] == "does not hold"
    assert judge(stronger, 1.5, 1.3, 1.0)[0] == "holds"
    assert judge(stronger, 1.002, 0.999, 1.0)[0] == "does not hold"                     # no difference
    assert judge(stronger, 1.3, 0.9, 1.0)[0] == "mixed"
    assert [c.figure for c in CLAIMS] == [2, 3, 4, 5, 6, 7, 8]


def test_speed_table_has_plateaus():
    times, speeds = speed_table([10.0, 30.0], hold_s=6.0, ramp_s=1.0)
    assert times == [0.0, 6.0, 7.0, 13.0] and speeds == [10.0, 10.0, 30.0, 30.0]


@pytest.mark.ros
@pytest.mark.slow
@pytest.mark.timeout(1000)
def test_quick_report_through_the_ros_nodes(tmp_path):
    out = tmp_path / "report"
    proc = subprocess.run([sys.executable, "-m", "eps_sim.report.cli", "--out", str(out), "--quick"],
                          capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr
    page = (out / "report.html").read_text(encoding="utf-8")
    doc = json.loads((out / "report.json").read_text())
    # every figure is on the page with its picture and a verdict
    for fig in range(1, 9):
        assert f"<h2 id='fig{fig}'>Fig. {fig} " in page, fig
    for png in [doc["fig1"]["png"]] + [c["png"] for c in doc["claims"]]:
        assert f"src='{png}'" in page and (out / png).stat().st_size > 5000
    verdicts = re.findall(r"Verdict: ([^<]+)\.</p>", page)
    assert len(verdicts) == 8
    # the seed's Chinese quotations, marked as such for the browser's CJK font (one for Fig. 1 and each claim)
    quoted = re.findall(r"<blockquote><span lang='zh-Hans'>([^<]+)</span>", page)
    assert len(quoted) == 8 and all(re.search(r"[\u4e00-\u9fff]", q) for q in quoted), quoted
    assert ':lang(zh){font-family:"Noto Sans CJK SC"' in page
    assert all(v.startswith(VERDICTS) for v in verdicts), verdicts
    assert [c["figure"] for c in doc["claims"]] == [2, 3, 4, 5, 6, 7, 8]
    assert all(c["verdict"] in VERDICTS for c in doc["claims"])
    # the figures come from recorded bags, each equal to the batch engine
    assert doc["engine"] == "ros"
    for run in doc["runs"].values():
        assert run["source_kind"] == "bag" and (out / "runs").exists()
        assert run["max_abs_diff_to_batch"] <= 1e-12
    # Fig. 1: the analytic values, and the recorded steady states on eq. 20
    f1 = doc["fig1"]
    assert round(f1["analytic"]["peak_speed_mps"], 2) == 55.90 and round(f1["analytic"]["peak_gain_1_s"], 2) == 11.18
    assert "55.90 m/s" in page and "11.18 1/s" in page
    assert f1["max_abs_relative_error_2dof"] < 1e-3
    assert f1["verdict"].startswith("holds")
    # the model's answers to the claims (3-DOF linear, chosen roll kinematics): yaw rate and lateral
    # acceleration are weaker with roll, the front slip is not stronger
    by_fig = {c["figure"]: c for c in doc["claims"]}
    assert by_fig[3]["ratio_steady_3dof_to_2dof"] < 0.95 and by_fig[4]["ratio_steady_3dof_to_2dof"] < 0.95
    assert by_fig[7]["verdict"] == "does not hold"
    assert "Fig. 7" in proc.stdout and "report.html" in proc.stdout


def test_a_worker_killed_during_the_reports_runs_is_one_error(tmp_path, monkeypatch):
    """A run's worker process of `eps-sim report` killed (kill -9, the OOM killer) breaks the pool: the
    report stops with one ReportError saying so (the CLI's one line, exit 2), not a traceback. The
    pool here is a stand-in whose futures fail as a broken ProcessPoolExecutor's do."""
    import contextlib
    from concurrent.futures import Future
    from concurrent.futures.process import BrokenProcessPool
    from eps_sim.report import runs

    class BrokenPool:
        def __init__(self, *args, **kwargs):
            pass

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            return False

        def submit(self, *args):
            future = Future()
            future.set_exception(BrokenProcessPool("A process in the process pool was terminated abruptly"))
            return future
    monkeypatch.setattr(runs, "ProcessPoolExecutor", BrokenPool)
    monkeypatch.setattr(runs, "run_domains", lambda n: contextlib.nullcontext(list(range(1, n + 1))))
    specs = [runs.RunSpec("a", "step_steer.yaml", "step"), runs.RunSpec("b", "step_steer.yaml", "step")]
    with pytest.raises(runs.ReportError, match=r"^a worker process died \(killed, or out of memory\) with 2 run\(s\) "
                                               r"unfinished: run the report again$"):
        runs.run_all(specs, {s.name: tmp_path / "x.yaml" for s in specs}, tmp_path, jobs=2)
