"""ISO 4138 constant radius (driver.path.type: constant_radius): the path driver holds a circle while the
speed rises slowly, and `analyze` reads the understeer gradient off the run; checked against the linear
bicycle's closed form (seed 000 eq. 18-19) and the circle actually driven."""
import math
from pathlib import Path

import pytest
import yaml

from eps_sim import paths
from eps_sim.analysis.metrics import analyze
from eps_sim.batch.engine import BatchEngine, run_batch
from eps_sim.driver.lane_change import CircleCourse
from eps_sim.models import handling
from eps_sim.params.errors import ParameterError
from eps_sim.scenario import load_scenario, write_variant

SHIPPED = paths.config_dir() / "scenarios" / "iso4138_constant_radius.yaml"
#: The shipped run's a_y passes the fit's 4 m/s^2 at u = 20 m/s (56.4 s on its 8 -> 22 m/s ramp from 5 to
#: 65 s); the samples after it are outside every figure these tests read (the fit and the radius driven).
FIT_END_S = 57.0


def variant(tmp_path: Path, **changes) -> Path:
    data = yaml.safe_load(write_variant(SHIPPED, tmp_path, file_name="cr.yaml").read_text())
    for key, value in changes.items():
        section, _, name = key.partition(".")
        if name:
            data[section][name] = value
        else:
            data[key] = value
    path = tmp_path / "cr.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def test_the_target_is_on_the_circle_ahead_along_the_arc():
    course = CircleCourse(50.0, "left")
    dx, dy = course.preview_offset(0.0, 0.0, 1.0, 0.0, 10.0)        # at the entry, heading along x
    angle = -math.pi / 2 + 10.0 / 50.0
    assert (dx, dy) == pytest.approx((50.0 * math.cos(angle), 50.0 + 50.0 * math.sin(angle)))
    dx, dy = CircleCourse(50.0, "right").preview_offset(0.0, 0.0, 1.0, 0.0, 10.0)
    assert dy < 0.0 and dx > 0.0


def test_the_linear_bicycle_gives_its_closed_form_understeer_gradient(tmp_path):
    """The shipped manoeuvre (the same 60 s speed ramp: quasi-steady) with the linear bicycle, at 10 ms steps
    and to FIT_END_S: the gradient is a steady-state property (the body's ZOH is exact at any step; at 1 ms
    the gradient differs by 0.06 %, r2 and the radius driven by less), and every body step on the ramp
    re-discretises the body at its new speed."""
    path = variant(tmp_path, model={"dof": "bicycle", "linear": True}, timing={"dt": 0.01, "duration": FIT_END_S})
    scenario = load_scenario(path)
    run_batch(scenario, tmp_path / "run")
    m = analyze(tmp_path / "run" / "trajectory.npz", tmp_path / "analysis")["metrics"]["constant_radius"]
    k_us = handling.understeer_gradient(scenario.vehicle.body, scenario.vehicle.tyres)
    assert m["understeer_gradient"]["rad_per_mps2"] == pytest.approx(k_us, rel=0.01)
    assert m["understeer_gradient"]["r2"] > 0.999
    assert m["radius_driven_m"]["mean"] == pytest.approx(100.0, rel=0.01)       # the driver holds the circle
    assert m["speed_range_mps"][1] > m["speed_range_mps"][0] + 5.0
    assert (tmp_path / "analysis" / "understeer.png").exists()


def test_the_shipped_run_of_the_car_on_brush_tyres(tmp_path):
    """The shipped file, run to FIT_END_S (the figures are those of the whole run, bit for bit), analysed
    without plots (none is checked here)."""
    BatchEngine(load_scenario(SHIPPED)).run(int(round(FIT_END_S / 0.001))).save(tmp_path / "trajectory.npz")
    m = analyze(tmp_path / "trajectory.npz", tmp_path / "analysis", scenario=SHIPPED,
                make_plots=False)["metrics"]["constant_radius"]
    linear = handling.understeer_gradient(load_scenario(SHIPPED).vehicle.body, load_scenario(SHIPPED).vehicle.tyres)
    # the brush tyres lose cornering stiffness with load and slip: more understeer than the linear car's
    assert m["understeer_gradient"]["rad_per_mps2"] > linear
    assert m["radius_driven_m"]["min"] > 95.0 and m["radius_driven_m"]["max"] < 105.0
    assert "steering_wheel_angle_gradient" in m and "roll_gradient" in m


def test_a_circle_without_a_radius_names_the_key(tmp_path):
    path = variant(tmp_path)
    data = yaml.safe_load(path.read_text())
    del data["driver"]["path"]["radius"]
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    with pytest.raises(ParameterError, match=r"driver\.path\.radius: missing") as err:
        load_scenario(path)
    assert err.value.key == "driver.path.radius"
