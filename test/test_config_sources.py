"""README's "Parameter files": every value of the car's files in config/ carries its unit and its source,
and a chosen value (``chosen: true``) says why in a note, in every file of config/."""
from __future__ import annotations

from pathlib import Path
from typing import Any, Iterator

import pytest
import yaml

from helpers import REPO

CONFIG = REPO / "config"
#: The car's files: each value a quantity entry {value, unit, source}.
CAR_FILES = ("vehicles", "controllers", "tyres", "controllability")


def entries(node: Any, key: str = "") -> Iterator[tuple[str, dict]]:
    """Every quantity entry (a mapping with a number as ``value``) of a YAML document, by its key."""
    if isinstance(node, dict):
        if "value" in node and isinstance(node["value"], (int, float)):
            yield key, node
            return
        for name, child in node.items():
            yield from entries(child, f"{key}.{name}" if key else str(name))
    elif isinstance(node, list):
        for i, child in enumerate(node):
            yield from entries(child, f"{key}[{i}]")


def config_files(*directories: str) -> list[Path]:
    return sorted(p for d in directories for p in (CONFIG / d).rglob("*.yaml")) if directories else \
        sorted(CONFIG.rglob("*.yaml"))


def test_the_finders_find_what_a_file_states():
    document = yaml.safe_load("body: {mass: {value: 1000.0, unit: kg, source: s}, note: x, width: 1.8}\n"
                              "list: [{value: 2, unit: m}, {value: [1, 2]}, 3]\n")
    assert [key for key, _ in entries(document)] == ["body.mass", "list[0]"]
    assert list(bare_numbers(document)) == ["body.width", "list[2]"]


def bare_numbers(node: Any, key: str = "") -> Iterator[str]:
    """The keys of numbers written bare (not as a {value, unit, source} entry)."""
    if isinstance(node, dict) and "value" not in node:
        for name, child in node.items():
            yield from bare_numbers(child, f"{key}.{name}" if key else str(name))
    elif isinstance(node, list):
        for i, child in enumerate(node):
            yield from bare_numbers(child, f"{key}[{i}]")
    elif isinstance(node, (int, float)) and not isinstance(node, bool):
        yield key


@pytest.mark.parametrize("path", config_files(*CAR_FILES), ids=lambda p: str(p.relative_to(CONFIG)))
def test_every_value_of_the_cars_files_has_its_unit_and_its_source(path):
    text = path.read_text(encoding="utf-8")
    document = yaml.safe_load(text)
    for key, entry in entries(document):
        assert entry.get("unit"), f"{path}: {key}: no unit"
        assert entry.get("source"), f"{path}: {key}: no source"
    bare = list(bare_numbers(document))
    if path.parent.name == "tyres":      # a coefficient table: its header states the unit and the source
        assert not bare or ("# SOURCE." in text and "everything else \"1\"" in text), path
    else:
        assert bare == [], f"{path}: numbers without unit and source: {bare}"


@pytest.mark.parametrize("path", config_files(), ids=lambda p: str(p.relative_to(CONFIG)))
def test_every_chosen_value_says_why(path):
    for key, entry in entries(yaml.safe_load(path.read_text(encoding="utf-8"))):
        if entry.get("chosen"):
            assert entry.get("note"), f"{path}: {key}: chosen without a note"
