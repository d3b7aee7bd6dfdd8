"""README "Testing your node": the list of the toolkit's functions and fixtures, one example each.

The list is parsed from README.md (never copied here): it names every fixture of the eps_sim plugin
and every public function of eps_sim.testing.signals and .oracle; every example parses and uses only
names that exist; the signal and oracle examples run on a good step response and bags (and the
assertions among them fail on a bad one); the fixtures' examples run in order in one ROS test.
"""
from __future__ import annotations

import ast
import builtins
import importlib
import inspect
import pkgutil
import re
from pathlib import Path

import pytest
from geometry_msgs.msg import TwistStamped
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState

import eps_sim.testing
from eps_sim.testing import oracle, plugin, signals
from eps_sim.testing.capture import TopicCapture
from eps_sim.testing.clock import SteppedClock
from eps_sim.testing.sim import InProcessNodes, NodeProcesses
from helpers import JOINTS, at, first_order, second_order_formula, set_position_1, time_axis, write_bag

README = Path(__file__).resolve().parents[1] / "README.md"
SCENARIO = Path(__file__).resolve().parent / "data" / "short_step.yaml"
ITEM = re.compile(r"^- `(?P<name>[\w.]+)`(?P<text>.*): `(?P<example>[^`]+)`$")
#: the lists whose examples start ROS: run in one ROS test, in order (the others run in pure tests)
ROS_LISTS = ("Fixtures", "Contexts")
#: the toolkit's functions besides signals, oracle and the fixtures that a user's test calls
OTHER_PUBLIC = {"required_from_names", "isolated_context", "reserve_domain", "domain_env"}
#: what the fixtures' examples call methods on: the objects the fixtures (or sim_nodes) hand out
INSTANCES = {"sim_clock": (SteppedClock,), "capture": (TopicCapture,), "nodes": (InProcessNodes, NodeProcesses)}
#: examples that need more than the test can give (a recorded drive, a node of your own): parsed, not run
PARSE_ONLY = {"node_replay"}
#: names an example may use without defining them: the data the section's intro names, message types
GIVEN = {"t", "y", "bag", "reference", "SCENARIO", "tmp_path", "JointState", "Odometry", "TwistStamped"}


def section() -> str:
    return README.read_text(encoding="utf-8").split("\n## Testing your node\n", 1)[1].split("\n## ", 1)[0]


def lists() -> dict[str, list[dict[str, str]]]:
    """The section's lists of items, by the first word of the paragraph before each list."""
    out: dict[str, list[dict[str, str]]] = {}
    heading, previous = None, ""
    for line in section().splitlines():
        if line.startswith("- "):
            m = ITEM.match(line)
            assert m is not None, f"a list item without the form - `name` ...: `example`: {line}"
            out.setdefault(heading, []).append(m.groupdict())
        elif line.strip() and not previous.strip():
            heading = line.split()[0]
        previous = line
    return out


def items() -> list[dict[str, str]]:
    return [item for group in lists().values() for item in group]


def defined_in(module) -> set[str]:
    return {n for n, v in vars(module).items() if not n.startswith("_")
            and (inspect.isfunction(v) or inspect.isclass(v)) and v.__module__ == module.__name__}


def toolkit_names() -> dict[str, object]:
    """Every public function and class defined in a module of eps_sim.testing."""
    out = {}
    for info in pkgutil.iter_modules(eps_sim.testing.__path__):
        module = importlib.import_module(f"eps_sim.testing.{info.name}")
        out.update({n: getattr(module, n) for n in defined_in(module)})
    return out


def plugin_fixtures() -> set[str]:
    """The fixtures plugin.py defines (functions decorated with pytest.fixture), from its source."""
    tree = ast.parse(Path(inspect.getsourcefile(plugin)).read_text(encoding="utf-8"))
    return {f.name for f in tree.body if isinstance(f, ast.FunctionDef)
            and any("fixture" in ast.unparse(d) for d in f.decorator_list)}


def free_and_bound(code: str) -> tuple[set[str], set[str]]:
    """(names the code reads, names it binds: assignments, loop targets, lambda and comprehension variables)."""
    tree = ast.parse(code)
    loaded, bound = set(), set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Name):
            (loaded if isinstance(node.ctx, ast.Load) else bound).add(node.id)
        elif isinstance(node, ast.arg):
            bound.add(node.arg)
    return loaded, bound


# --------------------------------------------------------------------------------------------- the list
def test_the_list_names_every_fixture_and_every_signal_and_oracle_function():
    names = {item["name"] for item in items()}
    roots = {name.split(".")[0] for name in names}             # sim_clock.advance: the sim_clock fixture
    assert plugin_fixtures() <= roots, f"fixtures missing from README: {sorted(plugin_fixtures() - roots)}"
    text = section()
    for module in (signals, oracle):
        for name in defined_in(module):
            if inspect.isfunction(getattr(module, name)):
                assert name in names, f"{module.__name__}.{name} has no item in README"
            else:
                assert f"`{name}`" in text, f"{module.__name__}.{name} is not mentioned in README"
    assert OTHER_PUBLIC <= names, sorted(OTHER_PUBLIC - names)
    assert set(ROS_LISTS) <= set(lists()) and pure_examples(), sorted(lists())


@pytest.mark.parametrize("item", items(), ids=lambda item: item["name"])
def test_each_item_names_something_that_exists_and_its_example_parses(item):
    toolkit, fixtures = toolkit_names(), plugin_fixtures()
    root, _, attr = item["name"].partition(".")
    if attr:
        assert root in INSTANCES, item["name"]
        assert any(hasattr(cls, attr) for cls in INSTANCES[root]), item["name"]
    else:
        assert root in toolkit or root in fixtures, item["name"]
    used = {ast.unparse(n) for n in ast.walk(ast.parse(item["example"])) if isinstance(n, (ast.Name, ast.Attribute))}
    assert item["name"] in used, f"the example of {item['name']} does not use it: {item['example']}"


def test_every_name_an_example_reads_is_given_a_fixture_a_toolkit_name_or_defined_before():
    known = GIVEN | plugin_fixtures() | set(toolkit_names()) | set(dir(builtins))
    for item in items():
        loaded, bound = free_and_bound(item["example"])
        unknown = loaded - bound - known
        assert not unknown, f"{item['name']}: {item['example']!r} reads {sorted(unknown)}"
        known |= bound


def test_the_name_checks_catch_a_wrong_item():
    """The checks above fail on an item that names nothing or reads an undefined name."""
    assert ITEM.match("- `assert_settles`: text: `assert_settles(t, y, 1.0, tol=0.01)`")
    assert not ITEM.match("- assert_settles: `assert_settles(t, y)`")
    assert "assert_setles" not in toolkit_names()
    loaded, bound = free_and_bound("for m in xs: f(m, lambda k: k + z)")
    assert loaded - bound == {"xs", "f", "z"}


# --------------------------------------------------------------------------------------------- run them
def pure_examples() -> list[dict[str, str]]:
    return [item for heading, group in lists().items() if heading not in ROS_LISTS for item in group]


def namespace(tmp_path: Path, bad: bool) -> dict:
    ns = dict(toolkit_names())
    if bad:   # settles at 1.2, rises slowly, overshoots 37 %; the run's bag differs in one field
        ns["t"] = time_axis(12.0)
        ns["y"] = 1.2 * second_order_formula(ns["t"], zeta=0.3, wn=5.0)
        ns["bag"] = write_bag(tmp_path / "bag", at(JOINTS, 3, set_position_1(0.7)))
    else:     # a first-order step, tau 0.05 s: 90 % at 0.115 s, no overshoot, settled at 1
        ns["t"] = time_axis(1.5)
        ns["y"] = first_order(ns["t"], tau=0.05, step_at=0.0)
        ns["bag"] = write_bag(tmp_path / "bag")
    ns["reference"] = write_bag(tmp_path / "reference")
    return ns


@pytest.mark.parametrize("item", pure_examples(), ids=lambda item: item["name"])
def test_each_signal_and_oracle_example_runs(item, tmp_path):
    exec(compile(item["example"], "README.md", "exec"), namespace(tmp_path, bad=False))


#: what each assertion says about the bad response (underdamped) or bag (position[1] 0.7 at step 3)
BAD_CASE_MESSAGE = {
    "assert_settles": r"settles at 1\.2 \(mean of t = 11\.5 to 12 s\), expected 1 ± 0\.01",
    "assert_rise_time": r"rise time 0\.\d+ s \(to 90 % of 0 -> 1\.2, from the step at t = 0 s\), required <= 0\.15 s",
    "assert_overshoot": r"overshoot 37\.\d % \(peak 1\.6\d* at t = 0\.6\d+ s, steady 1\.2\), required <= 5 %",
    "assert_within_band": r"leaves \[0, 1\] at t = 0\.\d+ s with 1\.0",
    "assert_bags_match": r"/steering/joint_states at t = 0\.003000 s: position\[1\] = 0\.7, reference 0\.6",
}


@pytest.mark.parametrize("item", [i for i in pure_examples() if i["name"].startswith("assert_")],
                         ids=lambda item: item["name"])
def test_each_assertion_example_fails_on_a_bad_response_or_bag(item, tmp_path):
    with pytest.raises(AssertionError, match=BAD_CASE_MESSAGE[item["name"]]):
        exec(compile(item["example"], "README.md", "exec"), namespace(tmp_path, bad=True))


@pytest.mark.ros
def test_the_fixture_examples_run_in_order(ros_context, ros_node, ros_executor, sim_nodes, sim_clock, topic_capture,
                                           tmp_path):
    ns = dict(toolkit_names(), SCENARIO=SCENARIO, tmp_path=tmp_path, JointState=JointState, Odometry=Odometry,
              TwistStamped=TwistStamped, ros_context=ros_context, ros_node=ros_node, ros_executor=ros_executor,
              sim_nodes=sim_nodes, sim_clock=sim_clock, topic_capture=topic_capture)
    ran = []
    for item in (item for heading in ROS_LISTS for item in lists()[heading]):
        if item["name"] in PARSE_ONLY:
            continue
        exec(compile(item["example"], "README.md", "exec"), ns)
        ran.append(item["name"])
    assert plugin_fixtures() - PARSE_ONLY <= {name.split(".")[0] for name in ran}
    assert ns["sim_clock"].k > 100 and ns["yaw_rate"][-1] > 0.001            # it ran past the step and turned
    assert (ns["run_bag"] / "metadata.yaml").exists()
