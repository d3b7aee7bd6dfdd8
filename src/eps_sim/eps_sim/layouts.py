"""Viewer layouts of the simulator's topics: a PlotJuggler layout (XML) and a Foxglove layout (JSON),
both written from one description, :data:`PANELS`.

A signal is named as the part output it shows (``plant.torsion_bar_torque``; or ``/topic:field``
with a field of the topic's CDR layout, eps_sim.nodes.cdr). Where it is carried -- topic, field,
message path, joint index -- comes from the topic table (eps_sim.nodes.topics.CARRIERS), the
topics' codecs and the message classes, so a layout can only name what exists; anything else is a
:class:`LayoutError` naming it. ``eps-sim layout plotjuggler|foxglove --out FILE [--add SIGNAL ...]``
writes one; config/layouts/ ships both for the default topics (kept equal to this by a test).
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Optional, Sequence

from .nodes import topics

#: What the shipped layouts show: (panel title, its signals, the signal on the x axis of an XY plot or None).
PANELS: tuple[tuple[str, tuple[str, ...], Optional[str]], ...] = (
    ("steering feel", ("plant.theta_h", "plant.torsion_bar_torque", "plant.handwheel_torque"), None),
    ("torsion-bar torque over lateral acceleration", ("plant.torsion_bar_torque",), "vehicle.a_y"),
    ("vehicle response", ("vehicle.r", "vehicle.a_y", "vehicle.beta", "vehicle.phi_dot", "plant.road_wheel_angle"), None),
    ("motor", ("controller.motor_command", "plant.motor_current", "plant.motor_voltage",
               "plant.assist_torque_column", "controller.assist_torque"), None),
)
FORMATS = ("plotjuggler", "foxglove")
COLORS = ("#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#17becf")


class LayoutError(ValueError):
    """A signal a layout cannot show; the message names it."""


@dataclass(frozen=True)
class Signal:
    """Where a signal is: ``topic``, the message ``path`` (dotted fields), and for a JointState the
    ``joint`` name and its ``index`` (``path`` is then the array: position, velocity or effort)."""
    name: str
    topic: str
    path: str
    joint: Optional[str] = None
    index: Optional[int] = None

    def plotjuggler(self) -> str:
        """PlotJuggler's series name (its ROS 2 parser: ``/topic/a/b``; JointState ``/topic/<joint>/<array>``)."""
        if self.joint is not None:
            return f"{self.topic}/{self.joint}/{self.path}"
        return f"{self.topic}/{self.path.replace('.', '/')}"

    def foxglove(self) -> str:
        """Foxglove's message path (``/topic.a.b``; a JointState array element by index)."""
        return f"{self.topic}.{self.path}" + (f"[{self.index}]" if self.index is not None else "")


def locate(name: str) -> Signal:
    """The signal ``part.output`` (a CARRIERS entry) or ``/topic:field`` (a field of the topic's layout)."""
    from .nodes import cdr
    from .nodes.codecs import topic_layouts
    if name.startswith("/"):
        topic, _, field = name.partition(":")
        if topic not in {t for t, _, _ in topics.EVERY_TOPIC}:
            raise LayoutError(f"{name!r}: no topic {topic} (the topics are {', '.join(t for t, _, _ in topics.EVERY_TOPIC)})")
    else:
        part, _, output = name.partition(".")
        carried = [(t, f) for p, o, t, f in topics.CARRIERS if (p, o) == (part, output)]
        if not carried:
            known = sorted({f"{p}.{o}" for p, o, _, _ in topics.CARRIERS})
            raise LayoutError(f"{name!r}: no topic carries it (signals: {', '.join(known)})")
        topic, field = carried[0]
    # (the handwheel command's layout depends on the driver's mode: a field of either will do)
    layout = next((lay for lay in (topic_layouts(mode)[topic] for mode in ("angle", "torque")) if field in lay.fields),
                  topic_layouts("angle")[topic])
    if field not in layout.fields:
        raise LayoutError(f"{name!r}: {topic} has no field {field!r} (fields: "
                          f"{', '.join(f for f in layout.fields if f not in ('sec', 'nanosec'))})")
    path = layout.paths[layout.fields.index(field)]
    if isinstance(layout, cdr.JointStateLayout):
        array, index = path
        return Signal(name, topic, array, layout.names[index], index)
    return Signal(name, topic, ".".join(path))


def panels(extra: Sequence[str] = ()) -> list[tuple[str, list[Signal], Optional[Signal]]]:
    """:data:`PANELS` located, plus one panel of the ``extra`` signals (if any)."""
    out = [(title, [locate(s) for s in signals], locate(x) if x else None) for title, signals, x in PANELS]
    if extra:
        out.append(("added", [locate(s) for s in extra], None))
    return out


def plotjuggler_layout(extra: Sequence[str] = ()) -> str:
    """A PlotJuggler layout: one tab, one plot a panel, stacked (File -> Load layout)."""
    from xml.sax.saxutils import quoteattr   # here: it imports urllib, which the CLI's parser need not
    shown = panels(extra)
    areas = []
    for title, signals, x in shown:
        if x is None:
            curves = "".join(f'\n        <curve name={quoteattr(s.plotjuggler())} color="{COLORS[i % len(COLORS)]}"/>'
                             for i, s in enumerate(signals))
            mode = "TimeSeries"
        else:
            curves = "".join(f'\n        <curve name={quoteattr(f"{s.plotjuggler()} over {x.plotjuggler()}")} '
                             f'curve_x={quoteattr(x.plotjuggler())} curve_y={quoteattr(s.plotjuggler())} '
                             f'color="{COLORS[i % len(COLORS)]}"/>' for i, s in enumerate(signals))
            mode = "XYPlot"
        areas.append(f'     <DockArea name={quoteattr(title)}>\n      <plot mode="{mode}" style="Lines" flip_x="false" '
                     f'flip_y="false">\n       <range left="0" right="1" top="1" bottom="0"/>\n       <limitY/>'
                     f'{curves}\n      </plot>\n     </DockArea>')
    sizes = ";".join([f"{1 / len(shown):.6f}"] * len(shown))
    return ("<?xml version='1.0' encoding='UTF-8'?>\n<root>\n <tabbed_widget name=\"Main Window\" parent=\"main_window\">\n"
            "  <Tab tab_name=\"eps_sim\" containers=\"1\">\n   <Container>\n"
            f"    <DockSplitter orientation=\"-\" count=\"{len(shown)}\" sizes=\"{sizes}\">\n"
            + "\n".join(areas) + "\n    </DockSplitter>\n   </Container>\n  </Tab>\n"
            "  <currentTabIndex index=\"0\"/>\n </tabbed_widget>\n <use_relative_time_offset enabled=\"0\"/>\n"
            " <previouslyLoaded_Datafiles/>\n</root>\n")


def _mosaic(ids: list[str], direction: str = "column"):
    """A balanced Foxglove mosaic tree of the panel ids."""
    if len(ids) == 1:
        return ids[0]
    half = (len(ids) + 1) // 2
    other = "row" if direction == "column" else "column"
    return {"first": _mosaic(ids[:half], other), "second": _mosaic(ids[half:], other), "direction": direction,
            "splitPercentage": round(100 * half / len(ids), 3)}


def foxglove_layout(extra: Sequence[str] = ()) -> str:
    """A Foxglove layout (JSON): one Plot panel a panel (Layouts -> Import from file)."""
    config = {}
    for i, (title, signals, x) in enumerate(panels(extra)):
        plot = {"foxglovePanelTitle": title, "showLegend": True, "legendDisplay": "floating",
                "showXAxisLabels": True, "showYAxisLabels": True, "isSynced": x is None,
                "paths": [{"value": s.foxglove(), "enabled": True, "timestampMethod": "headerStamp", "label": s.name,
                           "color": COLORS[j % len(COLORS)]} for j, s in enumerate(signals)],
                "xAxisVal": "timestamp" if x is None else "custom"}
        if x is not None:
            plot["xAxisPath"] = {"value": x.foxglove(), "enabled": True}
        config[f"Plot!eps_sim{i}"] = plot
    layout = {"configById": config, "globalVariables": {}, "userNodes": {}, "playbackConfig": {"speed": 1},
              "layout": _mosaic(list(config))}
    return json.dumps(layout, indent=2, ensure_ascii=False) + "\n"


WRITERS = {"plotjuggler": plotjuggler_layout, "foxglove": foxglove_layout}
#: the shipped files (config/layouts/), by format
SHIPPED = {"plotjuggler": "layouts/eps_sim.plotjuggler.xml", "foxglove": "layouts/eps_sim.foxglove.json"}
