"""The package builds with colcon (executables where `ros2 run` finds them), installs with pip, and the
docker files name real executables and config files."""
from __future__ import annotations

import os
import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from helpers import isolated_env

REPO = Path(__file__).resolve().parents[1]
pytestmark = pytest.mark.timeout(600)   # the first test's setup is a colcon build (its own limit: 300 s)
EXECUTABLES = ["sim_clock", "driver_input", "eps_controller", "steering_plant", "vehicle_body", "recorder", "bag_player",
               "eps-sim", "composed"]
#: executables that are no node of their own (the CLI; several nodes in one process)
NOT_NODES = {"eps-sim", "composed"}


def setup_py_nodes() -> set[str]:
    text = (REPO / "src/eps_sim/setup.py").read_text()
    return set(re.findall(r'^\s+"(\w+)": "eps_sim\.[\w.]+:main",$', text, re.M))


@pytest.fixture(scope="module")
def colcon_install(tmp_path_factory):
    base = tmp_path_factory.mktemp("colcon")
    colcon = Path(sys.executable).parent / "colcon"
    proc = subprocess.run([str(colcon), "build", "--base-paths", str(REPO / "src"), "--build-base",
                           str(base / "build"), "--install-base", str(base / "install")],
                          cwd=base, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return base / "install"


def test_colcon_build_puts_every_executable_where_ros2_run_finds_it(colcon_install, monkeypatch):
    from ament_index_python.packages import get_package_prefix, get_package_share_directory
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(colcon_install / "eps_sim"))
    prefix = Path(get_package_prefix("eps_sim"))
    for exe in EXECUTABLES:
        path = prefix / "lib" / "eps_sim" / exe
        assert path.is_file() and os.access(path, os.X_OK), path
    share = Path(get_package_share_directory("eps_sim"))
    assert (share / "package.xml").is_file() and (share / "rosdep.yaml").is_file()
    assert (share / "launch" / "sim.launch.py").read_bytes() == (REPO / "src/eps_sim/launch/sim.launch.py").read_bytes()
    for rel in ["vehicles/seed000_luo2020.yaml", "vehicles/seed001_ning2013.yaml", "scenarios/step_steer.yaml",
                "controllers/column_eps_default.yaml", "ros/sim_clock.yaml", "tyres/passenger_205_55r16.yaml"]:
        assert (share / "config" / rel).read_bytes() == (REPO / "config" / rel).read_bytes(), rel


@pytest.mark.ros
def test_installed_executable_runs_and_reports_a_bad_parameter(colcon_install):
    site = next((colcon_install / "eps_sim" / "lib").glob("python3*/site-packages"))
    env = dict(isolated_env(), PYTHONPATH=str(site), AMENT_PREFIX_PATH=str(colcon_install / "eps_sim"))
    exe = colcon_install / "eps_sim" / "lib" / "eps_sim" / "vehicle_body"
    proc = subprocess.run([sys.executable, str(exe), "--ros-args", "-p", "vehicle.body.mass:=-1.0"],
                          env=env, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2
    assert "vehicle.body.mass: must be > 0 kg (got -1)" in proc.stderr


def test_installed_package_finds_its_config_through_the_ament_index(colcon_install, tmp_path):
    site = next((colcon_install / "eps_sim" / "lib").glob("python3*/site-packages"))
    copy = tmp_path / "site"
    shutil.copytree(site / "eps_sim", copy / "eps_sim", ignore=shutil.ignore_patterns("config"))
    env = dict(os.environ, PYTHONPATH=str(copy), AMENT_PREFIX_PATH=str(colcon_install / "eps_sim"))
    env.pop("EPS_SIM_CONFIG_DIR", None)
    proc = subprocess.run([sys.executable, "-c", "import eps_sim.paths as p; print(p.config_dir())"],
                          env=env, capture_output=True, text=True, timeout=60, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert Path(proc.stdout.strip()) == colcon_install / "eps_sim" / "share" / "eps_sim" / "config"


@pytest.mark.slow
def test_pip_install_ships_the_config_as_package_data(tmp_path):
    target = tmp_path / "target"
    proc = subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "--no-deps", "--no-build-isolation",
                           "--target", str(target), str(REPO / "src" / "eps_sim")],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert (target / "eps_sim" / "config" / "vehicles" / "seed000_luo2020.yaml").is_file()
    assert not (target / "eps_sim" / "config").is_symlink()
    shipped = sorted(p.relative_to(REPO / "config") for p in (REPO / "config").rglob("*.*"))
    missing = [str(p) for p in shipped if not (target / "eps_sim" / "config" / p).is_file()]
    assert shipped and not missing, missing          # every config file, layouts included
    for exe in EXECUTABLES:
        assert (target / "bin" / exe).exists(), exe


def test_setup_py_registers_every_node():
    assert setup_py_nodes() == set(EXECUTABLES) - NOT_NODES


def test_docker_compose_services_name_existing_executables_and_config_files():
    compose = yaml.safe_load((REPO / "docker" / "compose.yaml").read_text())
    services = compose["services"]
    assert set(services) == setup_py_nodes()
    for name, service in services.items():
        cmd = service["command"]
        if cmd[:2] == ["bash", "-c"]:                      # the recorder: a fresh bag folder per run
            cmd = shlex.split(cmd[2].removeprefix("exec "))
        assert cmd[:3] == ["ros2", "run", "eps_sim"], name
        assert cmd[3] in setup_py_nodes(), name
        params = cmd[cmd.index("--params-file") + 1]
        assert params.startswith("/ws/config/")
        assert (REPO / "config" / params.removeprefix("/ws/config/")).is_file(), params
        assert yaml.safe_load((REPO / "config" / params.removeprefix("/ws/config/")).read_text())[cmd[3]]
    dockerfile = (REPO / "docker" / "Dockerfile").read_text()
    assert dockerfile.startswith("# ") and "FROM ros:jazzy" in dockerfile and "colcon build" in dockerfile
    assert compose["x-node"]["environment"]["ROS_DOMAIN_ID"] == "${ROS_DOMAIN_ID:-0}"   # the user's domain
    recorder = services["recorder"]["command"][2]
    assert "-p out:=/bags/step_steer_$$(date -u +%Y%m%dT%H%M%SZ)" in recorder       # $$: a literal $ in compose
    assert services["bag_player"]["command"][4] == "${BAG:-/bags/step_steer}"


def test_the_images_test_script_is_in_the_image_and_names_what_exists():
    script = REPO / "docker" / "test.sh"
    assert os.access(script, os.X_OK)
    assert subprocess.run(["bash", "-n", str(script)], capture_output=True).returncode == 0
    text = script.read_text()
    assert "COPY docker/test.sh /test.sh" in (REPO / "docker" / "Dockerfile").read_text()
    for launch in re.findall(r"ros2 launch eps_sim (\S+)", text):
        assert (REPO / "src/eps_sim/launch" / launch).is_file(), launch
    for exe in re.findall(r"ros2 run eps_sim (\S+)", text):
        assert exe in EXECUTABLES, exe
    from eps_sim.launching import LAUNCH_ARGUMENTS
    for argument in re.findall(r"(?<![\w/])(\w+):=", text):
        assert argument in {name for name, _, _ in LAUNCH_ARGUMENTS}, argument


#: import name -> rosdep key, for what eps_sim imports outside the standard library and itself
#: (ROS packages are their own keys)
ROSDEP_KEYS = {"numpy": "python3-numpy", "scipy": "python3-scipy", "yaml": "python3-yaml",
               "matplotlib": "python3-matplotlib", "tqdm": "python3-tqdm", "pytest": "python3-pytest",
               "lz4": "python3-lz4", "zstandard": "python3-zstandard", "threadpoolctl": "python3-threadpoolctl",
               "mcap": "python3-mcap-pip",
               "rosbags": "python3-rosbags-pip", "distributed": "python3-dask-distributed-pip"}


def package_imports() -> set[str]:
    """The top-level modules the package's source imports (stdlib and eps_sim left out)."""
    import ast
    found = set()
    for path in (REPO / "src/eps_sim/eps_sim").rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import):
                found.update(alias.name.split(".")[0] for alias in node.names)
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                found.add(node.module.split(".")[0])
    return {m for m in found if m not in sys.stdlib_module_names and m != "eps_sim"}


def test_package_xml_declares_everything_the_package_imports():
    import xml.etree.ElementTree as ET
    depends = {e.text for e in ET.parse(REPO / "src/eps_sim/package.xml").getroot().iter("exec_depend")}
    missing = {m: ROSDEP_KEYS.get(m, m) for m in package_imports() if ROSDEP_KEYS.get(m, m) not in depends}
    assert not missing, f"imported but not an exec_depend of package.xml: {missing}"
    assert "python3-tqdm" in depends and "rclpy" in depends   # (the check itself can see a declaration)


def test_every_pip_key_of_package_xml_is_defined_in_rosdep_yaml_and_pinned():
    import xml.etree.ElementTree as ET
    depends = {e.text for e in ET.parse(REPO / "src/eps_sim/package.xml").getroot().iter("exec_depend")}
    rules = yaml.safe_load((REPO / "src/eps_sim/rosdep.yaml").read_text())
    pinned = {line.split("==")[0].lower() for line in (REPO / "requirements.txt").read_text().splitlines()
              if "==" in line and not line.startswith("#")}
    dockerfile = (REPO / "docker" / "Dockerfile").read_text()
    pip_keys = {d for d in depends if d.endswith("-pip")}
    assert pip_keys and pip_keys <= set(rules), pip_keys - set(rules)
    for key in pip_keys:
        for package in rules[key]["ubuntu"]["pip"]["packages"]:
            assert package in pinned, f"{key}: {package} is not pinned in requirements.txt"
            assert re.search(rf"\b{re.escape(package)}\b", dockerfile), f"{key}: the Dockerfile does not install {package}"
