"""README's tables and its user example against what they describe: the Layout table's paths exist,
the Topics table lists every simulator topic with its type and publisher (eps_sim.nodes.topics, the
one statement of them), and the user example shown is the test file's own code."""
from __future__ import annotations

import re

import pytest

from eps_sim.nodes import topics
from helpers import REPO

README = (REPO / "README.md").read_text(encoding="utf-8")


def table_rows(heading: str) -> list[list[str]]:
    """The rows (cells, stripped) of the first table under the ``## heading`` of README."""
    section = README.split(f"\n## {heading}\n", 1)[1].split("\n## ", 1)[0]
    lines = [line for line in section.splitlines() if line.startswith("|")]
    return [[cell.strip() for cell in line.strip("|").split("|")] for line in lines[2:]]   # (header, rule)


def code_spans(cell: str) -> list[str]:
    return re.findall(r"`([^`]+)`", cell)


def test_the_layout_tables_paths_exist():
    rows = table_rows("Layout")
    assert len(rows) > 15
    for path_cell, _ in rows:
        paths = code_spans(path_cell)
        first = REPO / paths[0]
        for path in paths:          # a bare file name (`handling.py`) is beside the row's first path
            target = REPO / path if "/" in path else first.parent / path
            assert target.exists(), f"README Layout: {path} ({target}) does not exist"


def readme_topics() -> dict[str, tuple[str, str]]:
    """topic -> (type as README writes it, publisher cell) of the Topics table."""
    out = {}
    for row in table_rows("Topics"):
        names, type_cell, publisher = row[0], row[1], row[2]
        for name in code_spans(names):
            out[name] = (type_cell, publisher)
    return out


def test_the_topics_table_lists_every_simulator_topic_with_its_type_and_publisher():
    listed = readme_topics()
    for topic, type_name, publisher in topics.EVERY_TOPIC:
        assert topic in listed, f"README's Topics table lacks {topic}"
        readme_type, readme_publisher = listed[topic]
        assert readme_type == type_name.replace("/msg/", "/"), (topic, readme_type, type_name)
        assert readme_publisher.startswith(publisher), (topic, readme_publisher, publisher)
    # the lockstep's own topics (not participants' outputs) are listed too
    assert {"/clock", "/recorder/ack", "/diagnostics", "/sim_clock/end_of_run", "/tf"} <= set(listed)
    unknown = set(listed) - {t for t, _, _ in topics.EVERY_TOPIC} - {
        "/clock", "/recorder/ack", "/diagnostics", "/sim_clock/end_of_run", "/tf"}
    assert not unknown, f"README lists topics the simulator has not: {sorted(unknown)}"


def test_the_readmes_user_example_is_the_tests_own_code():
    shown = README.split("This is `test/test_user_example.py`", 1)[1].split("```python\n", 1)[1].split("```", 1)[0]
    source = (REPO / "test" / "test_user_example.py").read_text(encoding="utf-8")
    assert shown.startswith("def test_my_controller_steers_the_car(")
    assert shown in source, "README's user example differs from test/test_user_example.py"


@pytest.mark.parametrize("heading", ["Layout", "Topics"])
def test_a_table_is_found_under_its_heading(heading):
    assert len(table_rows(heading)) >= 15     # (a renamed heading would make the checks above vacuous)


def test_the_lockstep_defaults_the_readme_gives_are_the_scenarios():
    """"`lockstep.repair_after` (default 0.1 s)", "`lockstep.startup_timeout` (default 30 s)", "over the
    last 1024 steps", best_effort transport, `cpu: none` and `single` composition: as README says them."""
    from eps_sim.lockstep.protocol import MEMORY_STEPS
    from eps_sim.scenario import LockstepOptions
    defaults = LockstepOptions()
    for key in ("repair_after", "startup_timeout"):
        given = re.search(rf"`lockstep\.{key}` \(default ([\d.]+) s\)", README)
        assert given, key
        assert getattr(defaults, key) == float(given.group(1)), key
    assert int(re.search(r"each sample it took over the\s+last (\d+) steps", README).group(1)) == MEMORY_STEPS
    assert (defaults.transport, defaults.cpu, defaults.composition) == ("best_effort", "none", "single")
    assert "`lockstep.transport: best_effort`, the default" in README
    assert "The default, `single`," in README and "`cpu: none` (default)" in README
