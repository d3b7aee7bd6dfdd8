"""The PlotJuggler and Foxglove layouts (eps_sim.layouts): shipped files equal to what `eps-sim layout`
writes, every series / message path one that the viewer finds in our messages, holding the value of
the signal it is named after; an unknown signal is one line."""
from __future__ import annotations

import json
import re
import xml.etree.ElementTree as ET

import pytest
from rclpy.serialization import deserialize_message

from eps_sim import layouts, paths
from eps_sim.nodes import cdr, topics
from eps_sim.nodes.codecs import every_topic
from helpers import run_python_m


@pytest.mark.parametrize("fmt", layouts.FORMATS)
def test_the_shipped_layouts_are_what_eps_sim_layout_writes(fmt, tmp_path):
    out = tmp_path / "layout"
    proc = run_python_m("eps_sim.cli", "layout", fmt, "--out", out, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert out.read_text() == (paths.config_dir() / layouts.SHIPPED[fmt]).read_text()


def sample_messages() -> dict[str, tuple[object, dict[str, float]]]:
    """Per topic (both handwheel modes): a message encoded with a distinct value in every field of
    its layout, deserialized by rclpy, and {layout field: value}."""
    out = {}
    for mode in ("angle", "torque"):
        for topic, codec in every_topic(mode).items():
            fields = [f for f in codec.layout.fields if f not in ("sec", "nanosec")]
            values = {f: 1.0 + i / 8 for i, f in enumerate(fields)}
            msg = deserialize_message(codec.layout.encode(1, 2, *values.values()), codec.msg_type)
            out[f"{topic}#{mode}"] = (msg, values)
    return out


def foxglove_value(msg, path: str) -> float:
    """A Foxglove message path (after the topic) evaluated on a message: ``.a.b`` and ``[i]``."""
    value = msg
    for name, index in re.findall(r"\.(\w+)(?:\[(\d+)\])?", path):
        value = getattr(value, name)
        if index:
            value = value[int(index)]
    return float(value)


def plotjuggler_series(topic: str, msg) -> dict[str, float]:
    """The series PlotJuggler's ROS 2 parser makes of a message: JointState ``/topic/<name>/<array>``
    (plotjuggler-ros-plugins' JointStateMsgParser), else ``/topic/<field>/<field>``."""
    if hasattr(msg, "name") and hasattr(msg, "effort"):
        return {f"{topic}/{name}/{array}": getattr(msg, array)[i] for array in ("position", "velocity", "effort")
                if len(getattr(msg, array)) == len(msg.name) for i, name in enumerate(msg.name)}

    def walk(value, prefix):
        for field in value.get_fields_and_field_types():
            inner = getattr(value, field)
            if hasattr(inner, "get_fields_and_field_types"):
                yield from walk(inner, f"{prefix}/{field}")
            elif isinstance(inner, float):
                yield f"{prefix}/{field}", inner
    return dict(walk(msg, topic))


def carried_value(name: str, samples) -> float:
    """The value a signal has in the sample messages, by the topic table (CARRIERS), not the layout code."""
    part, output = name.split(".")
    topic, field = next((t, f) for p, o, t, f in topics.CARRIERS if (p, o) == (part, output))
    return next(v[field] for key, (_, v) in samples.items() if key.startswith(topic + "#") and field in v)


def test_every_foxglove_path_reads_the_signal_it_is_labelled_with():
    samples = sample_messages()
    layout = json.loads(layouts.foxglove_layout())
    checked = 0
    for panel in layout["configById"].values():
        entries = panel["paths"] + ([panel["xAxisPath"]] if "xAxisPath" in panel else [])
        for entry in entries:
            topic, path = re.match(r"(/[\w/]+?)((?:\.\w+(?:\[\d+\])?)+)$", entry["value"]).groups()
            msg, _ = next(m for key, m in samples.items() if key.startswith(topic + "#"))
            got = foxglove_value(msg, path)
            if "label" in entry:
                assert got == carried_value(entry["label"], samples), entry
            checked += 1
    assert checked == sum(len(s) + (x is not None) for _, s, x in layouts.PANELS)


def test_every_plotjuggler_series_exists_in_our_messages_and_holds_its_signal():
    samples = sample_messages()
    series = {}
    for key, (msg, _) in samples.items():
        series.update(plotjuggler_series(key.split("#")[0], msg))
    root = ET.fromstring(layouts.plotjuggler_layout())
    names = [c.get(a) for c in root.iter("curve") for a in ("curve_x", "curve_y") if c.get(a)]
    names += [c.get("name") for c in root.iter("curve") if not c.get("curve_x")]
    assert names and all(n in series for n in names), [n for n in names if n not in series]
    expected = {layouts.locate(s).plotjuggler(): carried_value(s, samples)
                for _, signals, x in layouts.PANELS for s in (*signals, *([x] if x else []))}
    assert {n: series[n] for n in names} == {n: expected[n] for n in names}


@pytest.mark.parametrize("signal", ["plant.omega_c", "/vehicle/odom:position_y", "driver.handwheel_torque",
                                    "vehicle.steering_axis_moment"])
def test_an_added_signal_gets_its_own_panel(signal):
    (title, (added,), _) = layouts.panels([signal])[-1]
    assert title == "added" and added.name == signal
    layout = json.loads(layouts.foxglove_layout([signal]))
    assert layout["configById"][f"Plot!eps_sim{len(layouts.PANELS)}"]["paths"][0]["value"] == added.foxglove()
    assert f'name="{added.plotjuggler()}"' in layouts.plotjuggler_layout([signal])


@pytest.mark.parametrize("signal, why", [
    ("vehicle.nope", "'vehicle.nope': no topic carries it"),
    ("/vehicle/nope:x", "'/vehicle/nope:x': no topic /vehicle/nope"),
    ("/vehicle/odom:nope", "'/vehicle/odom:nope': /vehicle/odom has no field 'nope'"),
], ids=["output", "topic", "field"])
def test_a_signal_that_does_not_exist_is_one_line_and_writes_nothing(signal, why, tmp_path):
    out = tmp_path / "layout.json"
    proc = run_python_m("eps_sim.cli", "layout", "foxglove", "--out", out, "--add", signal, timeout=120)
    assert proc.returncode == 2 and not out.exists()
    (line,) = proc.stderr.splitlines()
    assert line.startswith(f"eps-sim: error: --add {why}")


def test_a_joint_state_signal_names_its_joint_and_index():
    signal = layouts.locate("plant.torsion_bar_torque")
    assert (signal.topic, signal.path, signal.joint) == (topics.STEERING_JOINTS, "effort", "column")
    assert signal.index == topics.STEERING_JOINT_NAMES.index("column")
    assert isinstance(every_topic("angle")[topics.STEERING_JOINTS].layout, cdr.JointStateLayout)
