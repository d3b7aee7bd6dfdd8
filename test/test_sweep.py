"""`eps-sim sweep`: a spec's variants through the batch engine into one table; a variant exported as
scenario files reproduces its row; a refused value is a row with its status; a bad spec is one line."""
from __future__ import annotations

import csv
import json
import math
import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from eps_sim.batch.engine import BatchEngine
from eps_sim.scenario import load_scenario
from eps_sim.sweep.run import run_variant
from eps_sim.sweep.spec import load_spec
from helpers import run_python_m

REPO = Path(__file__).resolve().parents[1]
SCENARIO = REPO / "config" / "scenarios" / "step_steer.yaml"


def write_spec(tmp_path: Path, body: str, name: str = "spec.yaml") -> Path:
    path = tmp_path / name
    path.write_text(f"format: eps_sim/sweep/1\nscenario: {SCENARIO}\nduration: 1.5\n{body}", encoding="utf-8")
    return path


LHS = """parameters:
  vehicle.steering.torsion_bar_stiffness: {low: 80.0, high: 200.0}
  driver.speed.value: {low: 15.0, high: 30.0}
sampling: {method: lhs, n: 5, seed: 3}
"""


def sweep(*args: str) -> subprocess.CompletedProcess:
    return run_python_m("eps_sim.cli", "sweep", *args, timeout=300)


def rows(path: Path) -> list[dict]:
    with open(path, newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f))


def test_a_sweep_writes_one_row_per_variant_the_same_on_a_rerun(tmp_path):
    spec = write_spec(tmp_path, LHS)
    first = sweep(spec, "--out", tmp_path / "a", "--jobs", "2")
    assert first.returncode == 0, first.stderr
    assert "5 variants (5 ok, 0 invalid, 0 failed)" in first.stdout
    table = rows(tmp_path / "a" / "results.csv")
    assert [r["variant"] for r in table] == ["0", "1", "2", "3", "4"] and all(r["status"] == "ok" for r in table)
    stiffness = [float(r["vehicle.steering.torsion_bar_stiffness"]) for r in table]
    assert all(80.0 <= k <= 200.0 for k in stiffness) and len(set(stiffness)) == 5
    assert float(table[0]["step_steer.yaw_rate.steady_state_rad_s"]) > 0
    summary = json.loads((tmp_path / "a" / "sweep.json").read_text())
    assert summary["variants"] == 5 and summary["ok"] == 5 and "lhs" in summary["spec_text"]
    assert summary["plots"] == ["metrics_over_parameters.png", "sensitivity.png"]   # (a heat map needs 16 rows)
    assert all((tmp_path / "a" / name).stat().st_size > 10_000 for name in summary["plots"])
    assert set(summary["sensitivity"]["step_steer.yaw_rate.gain_1_s"]) == {
        "vehicle.steering.torsion_bar_stiffness", "driver.speed.value"}
    again = sweep(spec, "--out", tmp_path / "b", "--jobs", "1")
    assert again.returncode == 0, again.stderr
    assert (tmp_path / "a" / "results.csv").read_bytes() == (tmp_path / "b" / "results.csv").read_bytes()


def test_an_exported_variant_reproduces_its_row_and_trajectory(tmp_path):
    spec_path = write_spec(tmp_path, LHS.replace("driver.speed.value", "vehicle.tyres.front_cornering_stiffness")
                           .replace("{low: 15.0, high: 30.0}", "{low: 35000.0, high: 65000.0}"))
    assert sweep(spec_path, "--out", tmp_path / "out").returncode == 0
    table = rows(tmp_path / "out" / "results.csv")
    spec = load_spec(spec_path)
    for variant in (1, 4):
        done = sweep(spec_path, "--export", variant, "--out", tmp_path / f"v{variant}" / "scenario.yaml")
        assert done.returncode == 0, done.stderr
        exported = load_scenario(tmp_path / f"v{variant}" / "scenario.yaml")
        status, metrics = run_variant(str(exported.path), {}, None)
        assert status == "ok"
        row = table[variant]
        for name, value in metrics.items():
            assert math.isclose(value, float(row[name]), rel_tol=1e-9, abs_tol=1e-12), name
        direct = BatchEngine(load_scenario(tmp_path / "out" / "base_scenario.yaml", spec.variants()[variant])).run()
        again = BatchEngine(exported).run()
        for name, values in direct.signals.items():
            assert np.array_equal(values, again.signals[name], equal_nan=True), name


def test_exporting_a_variant_of_what_the_scenario_itself_states_keeps_the_variants_value(tmp_path):
    """analysis_weave.yaml states vehicle.steering.motor_damping itself (its `parameters`): an exported
    variant of a sweep over it loads to the variant's value, not back to the scenario's."""
    weave = REPO / "config" / "scenarios" / "analysis_weave.yaml"
    spec_path = tmp_path / "spec.yaml"
    spec_path.write_text(f"format: eps_sim/sweep/1\nscenario: {weave}\nduration: 1.5\nparameters:\n"
                         "  vehicle.steering.motor_damping: {values: [0.004, 0.01]}\nsampling: {method: grid}\n",
                         encoding="utf-8")
    assert load_scenario(weave).vehicle.steering.motor_damping == 0.002
    for variant, damping in ((0, 0.004), (1, 0.01)):
        done = sweep(spec_path, "--export", variant, "--out", tmp_path / f"v{variant}" / "scenario.yaml")
        assert done.returncode == 0, done.stderr
        assert load_scenario(tmp_path / f"v{variant}" / "scenario.yaml").vehicle.steering.motor_damping == damping


def test_a_refused_value_is_a_row_with_its_status_and_the_rest_runs(tmp_path):
    spec = write_spec(tmp_path, """parameters:
  vehicle.steering.torsion_bar_stiffness: {values: [-10.0, 115.0]}
sampling: {method: grid}
""")
    done = sweep(spec, "--out", tmp_path / "out")
    assert done.returncode == 0, done.stderr
    table = rows(tmp_path / "out" / "results.csv")
    assert table[0]["status"].startswith("invalid: the variant's values over ") and \
        "seed000_luo2020.yaml: vehicle.steering.torsion_bar_stiffness: must be > 0" in table[0]["status"], table[0]
    assert "ROS parameters" not in table[0]["status"]
    assert table[1]["status"] == "ok" and float(table[1]["step_steer.yaw_rate.steady_state_rad_s"]) > 0


def test_an_interrupted_sweep_resumes_with_what_is_missing(tmp_path):
    spec = write_spec(tmp_path, LHS)
    assert sweep(spec, "--out", tmp_path / "full").returncode == 0
    out = tmp_path / "cut"
    out.mkdir()
    # as an interruption leaves it: variants 0 and 3 finished, a line cut half-way
    full = {int(r["variant"]): r for r in rows(tmp_path / "full" / "results.csv")}
    def as_written(row: dict) -> dict:
        return {k: (v if k == "status" else int(v) if k == "variant" else float(v)) for k, v in row.items() if v != ""}
    lines = [json.dumps(as_written(full[i])) for i in (0, 3)]
    junk = ['{"variant": 99, "status": "ok"}', '{"variant": "1", "status": "ok"}', '{"variant": 2}', "[1, 2]", "\x00\x01"]
    (out / "results.partial.jsonl").write_text("\n".join(lines + junk) + '\n{"variant": 4, "sta', encoding="utf-8")
    done = sweep(spec, "--out", out, "--resume")
    assert done.returncode == 0, done.stderr
    assert (out / "results.csv").read_text() == (tmp_path / "full" / "results.csv").read_text()
    assert not (out / "results.partial.jsonl").exists()


KEPT_TWO = LHS.replace("sampling:", "metrics: [eps.motor_current_max_abs_A, eps.assist_share_at_peak_load]\nsampling:")


@pytest.mark.parametrize("other_body, line", [
    (KEPT_TWO.replace("seed: 3", "seed: 4"),
     r"variant 0 has vehicle\.steering\.torsion_bar_stiffness = \S+ there and \S+ in \S+other\.yaml: rows of another"),
    (KEPT_TWO.replace(", eps.assist_share_at_peak_load", ""),
     r"variant 0 keeps other metrics than \S+other\.yaml \(eps\.assist_share_at_peak_load\): rows of another"),
], ids=["other-values", "other-metrics"])
def test_resuming_from_the_rows_of_another_spec_is_one_line_and_changes_nothing(tmp_path, other_body, line):
    """--resume into a directory whose results.partial.jsonl holds rows of another sweep (other values,
    other metrics kept) would mix two sweeps in one table: one line naming the file, the variant and
    what differs, exit 2; the rows stay as they were."""
    from eps_sim.sweep import run as sweep_run
    first = load_spec(write_spec(tmp_path, KEPT_TWO))
    variants = first.variants()
    written = "".join(json.dumps({"variant": i, **variants[i], "status": "ok", **{m: 1.0 for m in first.metrics}}) + "\n"
                      for i in (0, 1))
    out = tmp_path / "out"
    out.mkdir()
    (out / sweep_run.PARTIAL).write_text(written, encoding="utf-8")
    done = sweep(write_spec(tmp_path, other_body, name="other.yaml"), "--out", out, "--resume")
    assert done.returncode == 2 and done.stderr.count("\n") == 1, done.stderr
    assert re.search(r"^eps-sim sweep: error: \S+results\.partial\.jsonl: " + line, done.stderr), done.stderr
    assert (out / sweep_run.PARTIAL).read_text(encoding="utf-8") == written


@pytest.mark.parametrize("body, line", [
    ("parameters: {vehicle.steering.torsion_bar_stifness: {low: 1.0, high: 2.0}}\nsampling: {method: lhs, n: 2}\n",
     "parameters.vehicle.steering.torsion_bar_stifness: not a quantity of step_steer.yaml; did you mean "
     "vehicle.steering.torsion_bar_stiffness?"),
    ("parameters: {vehicle.body.mass: {low: 2.0, high: 1.0}}\nsampling: {method: lhs, n: 2}\n",
     "parameters.vehicle.body.mass: low (2) must be below high (1)"),
    ("parameters: {vehicle.body.mass: {low: 1.0, high: 2.0}}\nsampling: {method: sobol, n: 2}\n",
     "sampling.method: must be one of grid, random, lhs (got 'sobol')"),
    ("parameters: {vehicle.body.mass: {low: 1.0, high: 2.0}}\nsampling: {method: grid}\n",
     "parameters.vehicle.body.mass.steps: a grid over a range needs steps"),
    ("parameters: {vehicle.body.mass: {values: [1.0]}}\nsampling: {method: random, n: 3}\n",
     "parameters.vehicle.body.mass.values: explicit values need sampling method grid"),
    ("parameters: {vehicle.body.mass: {low: 1.0, high: 2.0}}\nsampling: {method: lhs, n: 0}\n",
     "sampling.n: must be an integer >= 1 (got 0)"),
    ("parameters: {vehicle.body.mass: {low: 1.0, high: 2.0}}\nsampling: {method: lhs, n: 2.5e0}\n",
     "sampling.n: must be an integer >= 1 (got 2.5)"),
    ("parameters: {vehicle.body.mass: {low: 1.0, high: 2.0}}\nsampling: {method: lhs, n: 1e12}\n",
     "sampling.n: 1000000000000 variants is more than a spec may have (10000000)"),
    ("parameters: {vehicle.body.mass: {low: 1.0, high: 2.0}}\nsampling: {method: lhs, n: 2}\nmetric: all\n",
     "metric: unknown key"),
    # a misspelt metric would be a column of NaN: refused, against the base scenario's own metrics
    ("parameters: {vehicle.body.mass: {low: 1.0, high: 2.0}}\nsampling: {method: lhs, n: 2}\n"
     "metrics: [eps.motor_current_max_abs_A, step_steer.yaw_rate_response_time_s]\n",
     "metrics: 'step_steer.yaw_rate_response_time_s' is no metric of step_steer.yaml; did you mean "
     "step_steer.yaw_rate.response_time_s?"),
    # more variants than a spec may hold (their values live in memory): refused before any is drawn
    ("parameters: {vehicle.body.mass: {low: 1.0, high: 2.0}}\nsampling: {method: lhs, n: 1000000000000000000000000000000}\n",
     "sampling.n: 1000000000000000000000000000000 variants is more than a spec may have (10000000); split the study"),
    ("parameters: {vehicle.body.mass: {low: 1.0, high: 2.0, steps: 5000}, vehicle.body.yaw_inertia: "
     "{low: 1.0, high: 2.0, steps: 5000}}\nsampling: {method: grid}\n",
     "parameters: the grid has 25000000 variants, more than a spec may have (10000000)"),
])
def test_a_bad_spec_is_one_line_naming_file_key_and_reason(tmp_path, body, line):
    spec = write_spec(tmp_path, body)
    done = sweep(spec, "--out", tmp_path / "out")
    assert done.returncode == 2 and done.stdout == ""
    assert done.stderr.count("\n") == 1 and done.stderr.startswith(f"eps-sim sweep: error: {spec}: ")
    assert line in done.stderr, done.stderr
    assert not (tmp_path / "out").exists()


def test_counts_written_in_scientific_notation_are_the_whole_numbers_they_read(tmp_path):
    """``n: 1e4`` as a person writes it (YAML reads a float): the same spec as ``n: 10000``; and so a
    grid's ``steps`` and the ``seed``."""
    plain = load_spec(write_spec(tmp_path, LHS, "plain.yaml"))
    written = load_spec(write_spec(tmp_path, LHS.replace("n: 5, seed: 3", "n: 5e0, seed: 3.0"), "written.yaml"))
    assert (written.n, written.seed) == (5, 3) and type(written.n) is int and written.variants() == plain.variants()
    grid = load_spec(write_spec(tmp_path, "parameters: {vehicle.body.mass: {low: 1.0, high: 2.0, steps: 3e0}}\n"
                                          "sampling: {method: grid}\n", "grid.yaml"))
    assert [v["vehicle.body.mass"] for v in grid.variants()] == [1.0, 1.5, 2.0]


def test_a_list_of_metrics_keeps_those_columns_only(tmp_path):
    spec = write_spec(tmp_path, LHS + "metrics: [step_steer.yaw_rate.response_time_s, eps.motor_current_max_abs_A]\n")
    done = sweep(spec, "--out", tmp_path / "out")
    assert done.returncode == 0, done.stderr
    rows = list(csv.DictReader(open(tmp_path / "out" / "results.csv", encoding="utf-8")))
    assert list(rows[0]) == ["variant", "vehicle.steering.torsion_bar_stiffness", "driver.speed.value", "status",
                             "eps.motor_current_max_abs_A", "step_steer.yaw_rate.response_time_s"]
    assert all(r["status"] == "ok" and 0.05 < float(r["step_steer.yaw_rate.response_time_s"]) < 0.5 for r in rows)


@pytest.mark.parametrize("args, line", [
    (("--out", "{file}"), "--out {file}: exists and is not a directory"),
    (("--out", "{file}/sub"), "--out {file}/sub: cannot be created, {file} is not a directory"),
    (("--export", "0", "--out", "{dir}"), "--out {dir}: is a directory (the exported scenario is a file: give its name)"),
    (("--export", "0", "--out", "{file}/v0.yaml"), "--out {file}: exists and is not a directory"),
], ids=["out-a-file", "out-under-a-file", "export-to-a-directory", "export-under-a-file"])
def test_an_out_the_sweep_cannot_write_is_one_line(tmp_path, args, line):
    """A file where the sweep's directory must be (or its parent), a directory where the exported
    scenario's file must be: one line naming --out and why, exit 2, nothing written."""
    spec = write_spec(tmp_path, LHS)
    (tmp_path / "a_file").write_text("mine", encoding="utf-8")
    (tmp_path / "a_dir").mkdir()
    names = {"file": tmp_path / "a_file", "dir": tmp_path / "a_dir"}
    done = sweep(spec, *(a.format(**names) for a in args))
    assert done.returncode == 2 and done.stderr == f"eps-sim sweep: error: {line.format(**names)}\n", done.stderr
    assert (tmp_path / "a_file").read_text(encoding="utf-8") == "mine" and not any((tmp_path / "a_dir").iterdir())


def test_exporting_a_variant_the_sweep_does_not_have_is_one_line(tmp_path):
    done = sweep(write_spec(tmp_path, LHS), "--export", 5, "--out", tmp_path / "x.yaml")
    assert done.returncode == 2 and "--export: no variant 5 (the sweep has 0..4)" in done.stderr


def test_the_shipped_10k_spec_loads_with_10000_variants_over_four_parameters():
    from eps_sim.sweep.spec import check_spec
    spec = load_spec(REPO / "config" / "sweeps" / "step_steer_10k.yaml")
    check_spec(spec)
    variants = spec.variants()
    assert len(variants) == 10_000 and len(variants[0]) == 4 and variants == spec.variants()


def test_a_variant_whose_run_raises_is_a_failed_row_not_the_end_of_the_sweep(tmp_path, monkeypatch):
    import eps_sim.batch.engine as engine

    class Exploding:
        def __init__(self, scenario):
            raise FloatingPointError("the column diverged")
    monkeypatch.setattr(engine, "BatchEngine", Exploding)
    status, metrics = run_variant(str(SCENARIO), {"vehicle.steering.torsion_bar_stiffness": 115.0}, None)
    assert status == "failed: FloatingPointError: the column diverged" and metrics == {}


def test_sensitivities_are_standardized_regression_coefficients():
    from eps_sim.sweep.plots import sensitivities
    rng = np.random.default_rng(0)
    x = rng.random((400, 3)) * [1.0, 100.0, 5.0]
    y = 3.0 * x[:, 0] - 0.02 * x[:, 1] + 0.0 * x[:, 2]
    src = sensitivities(x, y)
    expected = np.array([3.0 * x[:, 0].std(), -0.02 * x[:, 1].std(), 0.0]) / y.std()
    assert np.allclose(src, expected, atol=1e-9)
    assert np.isnan(sensitivities(x[:3], y[:3])).all()                     # fewer rows than parameters + 2
    assert np.isnan(sensitivities(np.c_[x[:, :2], np.ones(400)], y)).all()  # a constant parameter


def test_a_sweep_of_enough_variants_draws_a_heat_map(tmp_path):
    spec = write_spec(tmp_path, LHS.replace("n: 5", "n: 16"))
    done = sweep(spec, "--out", tmp_path / "out", "--quiet")
    assert done.returncode == 0, done.stderr
    summary = json.loads((tmp_path / "out" / "sweep.json").read_text())
    assert "heatmap.png" in summary["plots"] and (tmp_path / "out" / "heatmap.png").stat().st_size > 10_000


def test_the_figures_the_workers_draw_are_the_ones_one_process_draws(tmp_path, monkeypatch):
    """A local sweep's workers draw its figures while the parent writes the table: the same PNG files,
    byte for byte, and the same sensitivities as plot_sweep on the sweep's rows in one process."""
    from eps_sim.sweep import run as sweep_run
    from eps_sim.sweep.plots import plot_sweep
    given = {}

    def keep(table, parameters, kept, out):
        given.update(table=table, parameters=parameters, kept=kept)
        return figure_tasks(table, parameters, kept, out)
    figure_tasks = sweep_run.figure_tasks
    monkeypatch.setattr(sweep_run, "figure_tasks", keep)
    spec = load_spec(write_spec(tmp_path, LHS.replace("n: 5", "n: 16")))
    summary = sweep_run.run_sweep(spec, tmp_path / "out", jobs=2, progress=False)
    here = tmp_path / "here"
    here.mkdir()
    alone = plot_sweep(given["table"], given["parameters"], given["kept"], here)
    assert summary["plots"] == alone["plots"] == ["metrics_over_parameters.png", "heatmap.png", "sensitivity.png"]
    assert summary["sensitivity"] == alone["sensitivity"]
    for name in alone["plots"]:
        assert (tmp_path / "out" / name).read_bytes() == (here / name).read_bytes(), name


def test_a_worker_killed_mid_sweep_is_one_error_and_resume_finishes_the_table(tmp_path, monkeypatch):
    """A worker process killed during a sweep (kill -9, the kernel's OOM killer) takes the pool with it:
    run_sweep raises one SweepError saying how many variants are kept and how to resume (the CLI prints
    it on one line, exit 2); --resume then runs the rest, and the table is that of an unbroken sweep."""
    import functools
    import os
    import signal as signals
    from eps_sim.sweep import run as sweep_run
    spec = load_spec(write_spec(tmp_path, LHS.replace("n: 5", "n: 120")))
    sweep_run.run_sweep(spec, tmp_path / "whole", jobs=2, progress=False)
    task = sweep_run.run_task

    @functools.wraps(task)
    def dies_on_variant_60(base, chunk, metrics):
        if any(i == 60 for i, _ in chunk):
            os.kill(os.getpid(), signals.SIGKILL)
        return task(base, chunk, metrics)
    monkeypatch.setattr(sweep_run, "run_task", dies_on_variant_60)
    with pytest.raises(sweep_run.SweepError, match=r"a worker process died .* the (\d+) of 120 finished are kept in "
                                                   r".*--resume") as error:
        sweep_run.run_sweep(spec, tmp_path / "broken", jobs=2, progress=False)
    kept = int(re.search(r"the (\d+) of 120", str(error.value)).group(1))
    partial = (tmp_path / "broken" / sweep_run.PARTIAL).read_text().splitlines()
    assert len(partial) == kept < 120
    assert all(json.loads(line)["variant"] != 60 for line in partial)
    monkeypatch.setattr(sweep_run, "run_task", task)
    sweep_run.run_sweep(spec, tmp_path / "broken", jobs=2, resume=True, progress=False)
    assert (tmp_path / "broken" / "results.csv").read_bytes() == (tmp_path / "whole" / "results.csv").read_bytes()


def test_a_dask_scheduler_lost_mid_sweep_is_one_error_and_the_finished_variants_are_kept(tmp_path):
    """The cluster's scheduler gone during a sweep (killed, its machine down; here its LocalCluster closed
    from another thread once the first task's rows are in): one SweepError naming the scheduler, how many
    variants are kept and how to resume, instead of the client's tracebacks; the kept rows are whole."""
    import threading
    distributed = pytest.importorskip("distributed")
    from eps_sim.sweep import run as sweep_run
    spec = load_spec(write_spec(tmp_path, LHS.replace("n: 5", "n: 2000")))
    partial = tmp_path / "out" / sweep_run.PARTIAL
    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None)

    def close_when_rows_arrive():
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and not (partial.exists() and partial.read_text().strip()):
            time.sleep(0.05)
        cluster.close()
    closer = threading.Thread(target=close_when_rows_arrive)
    closer.start()
    try:
        with pytest.raises(sweep_run.SweepError, match=r"^--scheduler tcp://.*: the scheduler was lost with variants "
                                                       r"still to run .*: the (\d+) of 2000 finished are kept in .*"
                                                       r"--resume --scheduler ADDRESS$") as error:
            sweep_run.run_sweep(spec, tmp_path / "out", scheduler=cluster.scheduler_address, scheduler_timeout_s=2.0,
                                progress=False)
    finally:
        closer.join()
        cluster.close()
    kept = int(re.search(r"the (\d+) of 2000", str(error.value)).group(1))
    rows = [json.loads(line) for line in partial.read_text().splitlines()]
    assert 0 < len(rows) == kept < 2000 and all(row["status"] == "ok" for row in rows)


def test_a_scheduler_without_workers_says_the_tasks_wait_and_they_run_when_one_joins(tmp_path, capfd):
    """--scheduler of a cluster with no workers (a bare `dask scheduler`, an adaptive cluster before it
    scales): one line on stderr that the tasks wait for workers, instead of silence; a worker that
    joins then runs them, and the table is the local run's."""
    import threading
    distributed = pytest.importorskip("distributed")
    from eps_sim.sweep import run as sweep_run
    spec = load_spec(write_spec(tmp_path, LHS))
    sweep_run.run_sweep(spec, tmp_path / "local", jobs=1, progress=False)
    said: list[str] = []
    with distributed.LocalCluster(n_workers=0, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        def join_when_told():
            deadline = time.monotonic() + 20
            while time.monotonic() < deadline and not said:
                said.extend(line for line in capfd.readouterr().err.splitlines() if "has no workers yet" in line)
                time.sleep(0.05)
            cluster.scale(1)
        joiner = threading.Thread(target=join_when_told)
        joiner.start()
        try:
            sweep_run.run_sweep(spec, tmp_path / "dask", scheduler=cluster.scheduler_address, progress=False)
        finally:
            joiner.join()
    assert said == [f"eps-sim sweep: the scheduler at {cluster.scheduler_address} has no workers yet: the tasks wait "
                    f"for them (dask worker {cluster.scheduler_address}; Ctrl-C stops)"]
    assert (tmp_path / "dask" / "results.csv").read_bytes() == (tmp_path / "local" / "results.csv").read_bytes()


def test_a_logs_buffer_is_in_small_pages_and_kept_for_the_next_run():
    """The array runs' log (sweep.run._log_buffer): writable float64 memory, reused while it is large enough,
    and (Linux) excluded from transparent huge pages (docs/SWEEPS.md: their first touch cost a second)."""
    from eps_sim.sweep.run import _log_buffer
    log = _log_buffer((3, 4, 1000))
    log[:] = 1.0
    assert log.dtype == np.float64 and log.shape == (3, 4, 1000) and log.sum() == 12000.0
    assert _log_buffer((2, 4, 1000)).ctypes.data == log.ctypes.data        # the same memory again
    smaps = Path("/proc/self/smaps")
    if not smaps.exists():
        pytest.skip("no /proc/self/smaps to read the mapping's flags from")
    address, flags = log.ctypes.data, None
    for line in smaps.read_text().splitlines():
        head = line.split()[0]
        if "-" in head and not head.endswith(":"):
            low, high = (int(x, 16) for x in head.split("-"))
            inside = low <= address < high
        elif inside and line.startswith("VmFlags:"):
            flags = line.split()[1:]
    assert flags is not None and "nh" in flags, flags     # nh: MADV_NOHUGEPAGE


def test_a_sweep_on_a_dask_cluster_gives_the_table_of_the_local_run(tmp_path):
    """`--scheduler ADDRESS` (here a LocalCluster of two worker processes) runs the variants in tasks of
    16 on the cluster: the same results.csv, byte for byte, as the worker processes of this machine."""
    distributed = pytest.importorskip("distributed")
    from eps_sim.sweep.run import run_sweep
    spec = load_spec(write_spec(tmp_path, LHS.replace("n: 5", "n: 20")))
    run_sweep(spec, tmp_path / "local", jobs=2, progress=False)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        summary = run_sweep(spec, tmp_path / "dask", progress=False, scheduler=cluster.scheduler_address)
    assert summary["jobs"] == 2 and summary["ok"] == 20
    assert (tmp_path / "dask" / "results.csv").read_bytes() == (tmp_path / "local" / "results.csv").read_bytes()


def test_a_scheduler_that_is_not_there_is_one_line(tmp_path):
    """Nothing listens at the address: after --scheduler-timeout (not the 10 s default), one line, exit 2."""
    started = time.monotonic()
    done = sweep(write_spec(tmp_path, LHS), "--out", tmp_path / "out", "--scheduler", "tcp://127.0.0.1:9",
                 "--scheduler-timeout", "0.5")
    assert done.returncode == 2 and done.stderr.startswith("eps-sim sweep: error: --scheduler tcp://127.0.0.1:9: ")
    assert done.stderr.count("\n") == 1
    assert time.monotonic() - started < 8.0


def test_dask_scheduler_address_is_the_default_scheduler(tmp_path):
    """README: `--scheduler ADDRESS` or DASK_SCHEDULER_ADDRESS. With only the variable set, the sweep goes to
    that address (nothing listens there: the one line names it); with the variable empty it runs here."""
    import os
    env = dict(os.environ, DASK_SCHEDULER_ADDRESS="tcp://127.0.0.1:9")
    spec = write_spec(tmp_path, LHS)
    done = run_python_m("eps_sim.cli", "sweep", spec, "--out", tmp_path / "out", "--scheduler-timeout", "0.5",
                        env=env, timeout=120)
    assert done.returncode == 2 and done.stderr.startswith("eps-sim sweep: error: --scheduler tcp://127.0.0.1:9: ")
    env["DASK_SCHEDULER_ADDRESS"] = ""
    done = run_python_m("eps_sim.cli", "sweep", spec, "--out", tmp_path / "here", "--quiet", env=env, timeout=300)
    assert done.returncode == 0, done.stderr
    assert len(rows(tmp_path / "here" / "results.csv")) == 5


@pytest.mark.parametrize("value", ["0", "-1", "nan", "soon"])
def test_a_scheduler_timeout_that_is_not_a_positive_number_is_refused(tmp_path, value):
    done = sweep(write_spec(tmp_path, LHS), "--out", tmp_path / "out", "--scheduler-timeout", value)
    assert done.returncode == 2 and "argument --scheduler-timeout: must be a number of seconds > 0" in done.stderr


def test_each_variant_is_analysed_with_its_own_vehicle(tmp_path):
    """The ISO 4138 understeer gradient at the steering wheel divides by the steering ratio the analysis
    reads from the run's vehicle: a sweep over that ratio must use each variant's, as its exported
    scenario does (the base file's ratio would give every row the same conversion)."""
    spec_path = tmp_path / "ratio.yaml"
    spec_path.write_text(f"""format: eps_sim/sweep/1
scenario: {REPO / "config" / "scenarios" / "analysis_sis.yaml"}
parameters:
  vehicle.steering.steering_ratio: {{values: [12.0, 18.0]}}
sampling: {{method: grid}}
""", encoding="utf-8")
    assert sweep(spec_path, "--out", tmp_path / "out", "--quiet").returncode == 0
    table = rows(tmp_path / "out" / "results.csv")
    name = "steady_state.understeer_gradient_steering_wheel.deg_per_g"
    for variant in (0, 1):
        assert sweep(spec_path, "--export", variant, "--out", tmp_path / f"v{variant}.yaml").returncode == 0
        status, metrics = run_variant(str(tmp_path / f"v{variant}.yaml"), {}, None)
        assert status == "ok" and math.isclose(float(table[variant][name]), metrics[name], rel_tol=1e-9)
    assert not math.isclose(float(table[0][name]), float(table[1][name]), rel_tol=1e-3)


@pytest.mark.parametrize("jobs", ["0", "-2", "two"])
def test_a_bad_jobs_count_is_one_line(tmp_path, jobs):
    done = sweep(write_spec(tmp_path, LHS), "--out", tmp_path / "out", "--jobs", jobs)
    assert done.returncode == 2 and "argument --jobs: must be an integer >= 1" in done.stderr
    assert not (tmp_path / "out").exists()


def test_a_sweep_says_how_its_variants_ran(tmp_path):
    spec = write_spec(tmp_path, LHS.replace("n: 5", "n: 60"))
    done = sweep(spec, "--out", tmp_path / "out", "--jobs", "2")
    assert done.returncode == 0, done.stderr
    how = json.loads((tmp_path / "out" / "sweep.json").read_text())["how_run"]
    assert sum(how.values()) == 60 and how["as arrays"] >= 48, how
    assert f"{how['as arrays']} run as arrays" in done.stdout


def test_variants_run_as_arrays_give_the_rows_of_their_single_runs(tmp_path, monkeypatch):
    """A task of 60 variants runs them as one array run (eps_sim.batch.variants): every row, metric for
    metric, is the row of the variant run alone; the first variant (run alone) teaches the task which
    signals the analysis reads, and only those are recorded."""
    from eps_sim.sweep import run as sweep_run
    spec = load_spec(write_spec(tmp_path, LHS.replace("n: 5", "n: 60")))
    base = str(sweep_run.base_scenario(spec, tmp_path))
    variants = spec.variants()
    monkeypatch.setattr(sweep_run, "_READ", set())
    alone = []
    real = sweep_run._run_alone
    monkeypatch.setattr(sweep_run, "_run_alone", lambda scenario, metrics: alone.append(1) or real(scenario, metrics))
    got = sweep_run.run_chunk(base, list(enumerate(variants)), spec.metrics)
    assert [i for i, _, _ in got] == list(range(60)) and {status for _, status, _ in got} == {"ok"}
    assert len(alone) == 1                                       # 59 in one array run
    assert "vehicle.r" in sweep_run._READ and "vehicle.x" not in sweep_run._READ
    for i, status, metrics in got:
        assert (status, metrics) == run_variant(base, variants[i], spec.metrics), i


def test_a_variant_whose_analysis_reads_an_unrecorded_signal_is_run_alone(tmp_path, monkeypatch):
    from eps_sim.sweep import run as sweep_run
    spec = load_spec(write_spec(tmp_path, LHS.replace("n: 5", "n: 50")))
    base = str(sweep_run.base_scenario(spec, tmp_path))
    variants = spec.variants()
    expected = [run_variant(base, variants[i], spec.metrics) for i in range(50)]
    monkeypatch.setattr(sweep_run, "_READ", {"vehicle.r"})   # as if the analysis had read only the yaw rate
    monkeypatch.setattr(sweep_run, "MOST_PER_RUN", 25)       # two array runs of 25
    monkeypatch.setattr(sweep_run, "FEWEST_PER_RUN", 10)
    alone = []
    real = sweep_run._run_alone
    monkeypatch.setattr(sweep_run, "_run_alone", lambda scenario, metrics: alone.append(1) or real(scenario, metrics))
    got = sweep_run.run_chunk(base, list(enumerate(variants)), spec.metrics)
    assert [(status, metrics) for _, status, metrics in got] == expected
    # the first run's variants ran again alone, which taught the task what the second run records
    assert len(alone) == 25 and "plant.torsion_bar_torque" in sweep_run._READ


def test_variants_an_array_run_cannot_take_are_run_alone_with_the_same_rows(tmp_path):
    """The path-following driver (the car's yaw through the pose's quaternion, on floats) is not run as
    arrays: the task runs its variants one by one; a refused value among them is its row's status, as always."""
    from eps_sim.sweep import run as sweep_run
    path = tmp_path / "lane_change.yaml"
    path.write_text(f"""format: eps_sim/sweep/1
scenario: {REPO / "config" / "scenarios" / "iso3888_1_double_lane_change.yaml"}
duration: 0.5
parameters:
  vehicle.steering.torsion_bar_stiffness: {{values: [-1.0, {', '.join(str(80.0 + i) for i in range(49))}]}}
sampling: {{method: grid}}
""", encoding="utf-8")
    spec = load_spec(path)
    base = str(sweep_run.base_scenario(spec, tmp_path))
    variants = spec.variants()
    how: dict[str, int] = {}
    got = sweep_run.run_chunk(base, list(enumerate(variants)), spec.metrics, how)
    assert got[0][1].startswith("invalid: ") and {status for _, status, _ in got[1:]} == {"ok"}
    ways = {way.split(" (")[0]: n for way, n in how.items()}   # (a worker's first variant runs alone, to learn)
    assert set(ways) <= {"alone: the first of a worker", "alone: not as arrays"} and sum(ways.values()) == 49, how
    assert ways["alone: not as arrays"] >= 48, how
    for i in (1, 25, 49):
        assert got[i][1:] == run_variant(base, variants[i], spec.metrics)


def test_a_variant_that_diverges_in_an_array_run_is_a_failed_row_naming_the_step(tmp_path, monkeypatch):
    """A value the parameter checks let through but the model cannot carry (g = 1e300 m/s^2: the loads
    overflow at the first step) diverges within the array run; its row says so, run alone for the step,
    and the other variants of the run are their single runs' rows."""
    from eps_sim.sweep import run as sweep_run
    path = tmp_path / "gravity.yaml"
    path.write_text(f"""format: eps_sim/sweep/1
scenario: {SCENARIO}
duration: 1.5
parameters:
  vehicle.body.gravity: {{values: [9.81, 1.0e+300, 9.7, 9.9]}}
sampling: {{method: grid}}
""", encoding="utf-8")
    monkeypatch.setattr(sweep_run, "FEWEST_PER_RUN", 2)
    monkeypatch.setattr(sweep_run, "_READ", set())   # this process's earlier sweeps may have learnt another analysis
    spec = load_spec(path)
    base = str(sweep_run.base_scenario(spec, tmp_path))
    variants = spec.variants()
    how: dict[str, int] = {}
    got = sweep_run.run_chunk(base, list(enumerate(variants)), spec.metrics, how)
    assert got[1][1] == ("failed: Diverged: the run diverged: vehicle.x is not finite from t = 0.001 s (step 1) on; "
                         "a parameter or input beyond the model's range, or a dt too large for it") and got[1][2] == {}
    assert how["alone: its state diverged in the array run"] == 1 and how["as arrays"] >= 2, how
    for i in (0, 2, 3):
        assert got[i][1] == "ok" and got[i][1:] == run_variant(base, variants[i], spec.metrics)


def sweep_until_a_row_is_in(tmp_path: Path) -> tuple[Path, Path, subprocess.Popen, Path]:
    """(spec, out, the running `eps-sim sweep` process, its partial file) once its first task's rows are in:
    200 variants, four tasks of 50 on two workers."""
    spec = write_spec(tmp_path, LHS.replace("n: 5", "n: 200"))
    out = tmp_path / "cut"
    proc = subprocess.Popen([sys.executable, "-m", "eps_sim.cli", "sweep", str(spec), "--out", str(out), "--jobs", "2"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    partial = out / "results.partial.jsonl"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and not (partial.exists() and partial.read_text().count("\n") >= 1):
        time.sleep(0.05)
    assert partial.exists(), "no task finished within 120 s"
    return spec, out, proc, partial


def test_ctrl_c_keeps_the_finished_variants_and_says_how_to_go_on(tmp_path):
    """SIGINT (Ctrl-C) while tasks run: exit 130 at once (the running tasks are stopped, not waited
    for), the finished rows stay in results.partial.jsonl, the message names --resume, and the resumed
    sweep's table is the uninterrupted one's."""
    import os
    import signal
    import time
    spec, out, proc, partial = sweep_until_a_row_is_in(tmp_path)
    os.kill(proc.pid, signal.SIGINT)
    t0 = time.monotonic()
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130, (stdout, stderr)
    assert time.monotonic() - t0 < 10
    assert f"eps-sim sweep {spec} --out {out} --resume" in stderr and "Traceback" not in stderr
    kept = partial.read_text().splitlines()
    assert 1 <= len(kept) < 200 and not (out / "results.csv").exists()
    assert sweep(spec, "--out", out, "--resume", "--quiet").returncode == 0
    assert sweep(spec, "--out", tmp_path / "full", "--quiet").returncode == 0
    assert (out / "results.csv").read_bytes() == (tmp_path / "full" / "results.csv").read_bytes()


@pytest.mark.parametrize("how", ["SIGTERM", "SIGKILL"])
def test_a_sweep_terminated_or_killed_halfway_leaves_no_worker_and_keeps_its_rows(tmp_path, how):
    """SIGTERM (a timeout, a job scheduler) is Ctrl-C's path: one line naming --resume, exit 130. SIGKILL
    of the sweep's process ends its workers too (they die with their parent), instead of leaving two
    processes computing on. Either way the finished rows stay for --resume."""
    import os
    import signal
    spec, out, proc, partial = sweep_until_a_row_is_in(tmp_path)
    workers = [int(pid) for pid in subprocess.run(["pgrep", "-P", str(proc.pid)], capture_output=True,
                                                   text=True).stdout.split()]
    assert workers
    os.kill(proc.pid, getattr(signal, how))
    _, stderr = proc.communicate(timeout=60)
    if how == "SIGTERM":
        assert proc.returncode == 130 and stderr.strip().splitlines() == [
            f"eps-sim sweep: interrupted; the finished variants are kept in {out}; go on with: "
            f"eps-sim sweep {spec} --out {out} --resume"], stderr
    else:
        assert proc.returncode == -signal.SIGKILL
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline and any(os.path.exists(f"/proc/{pid}") for pid in workers):
        time.sleep(0.05)
    assert not any(os.path.exists(f"/proc/{pid}") for pid in workers), workers
    assert 1 <= len(partial.read_text().splitlines()) < 200


def test_stopping_the_workers_while_one_sends_a_result_does_not_hang(tmp_path):
    """Ctrl-C terminates the workers; one stopped in the middle of sending its result left the pool's
    reader waiting for the rest of the message for ever (a sweep still alive an hour after its Ctrl-C).
    Here the half-sent message is written by hand: closing the pool returns, and the process exits."""
    script = tmp_path / "half_sent.py"
    script.write_text(
        "import struct, time\n"
        "from eps_sim.sweep.run import LocalWorkers\n"
        "local = LocalWorkers(2)\n"
        "local.pool.submit(time.sleep, 60)\n"
        "time.sleep(1.0)\n"
        "local.pool._result_queue._writer._send(struct.pack('!i', 1_000_000) + b'x' * 10)  # the header and 10 bytes\n"
        "time.sleep(0.3)\n"
        "local.close(cancel=True)\n"
        "print('closed')\n", encoding="utf-8")
    proc = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0 and proc.stdout.strip() == "closed", proc.stderr
    assert "Traceback" not in proc.stderr


def test_tasks_in_threads_of_one_worker_keep_their_own_logs(tmp_path):
    """A Dask worker runs tasks in threads (`dask worker --nthreads N`): two array runs at once in one
    process must not share a log buffer; each task's rows are its variants' single-run rows."""
    import threading
    from eps_sim.sweep import run as sweep_run
    spec = load_spec(write_spec(tmp_path, LHS.replace("n: 5", "n: 100")))
    base = str(sweep_run.base_scenario(spec, tmp_path))
    variants = list(enumerate(spec.variants()))
    halves = [variants[:50], variants[50:]]
    got: list = [None, None]

    def task(i: int) -> None:
        got[i] = sweep_run.run_chunk(base, halves[i], spec.metrics)
    threads = [threading.Thread(target=task, args=(i,)) for i in (0, 1)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    for half, rows_of_half in zip(halves, got):
        for (i, overrides), (j, status, metrics) in zip(half, rows_of_half):
            assert i == j and (status, metrics) == run_variant(base, overrides, spec.metrics), i
