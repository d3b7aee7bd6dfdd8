"""Overrides of file values by dotted parameter names (the nodes' ``-p vehicle.body.mass:=1200``).

An override goes through the same loader as the file it overrides: the value is written into
the file's data (``body: {mass: ...}``) and the whole parameter set is built again, so ranges,
units and every cross-field check apply exactly as to the file. A name that is not a quantity
of the parameter set is refused with the closest valid name. Errors name the parameter(s), the
key (as a parameter name) and the reason, e.g.::

    ROS parameters over config/vehicles/seed000_luo2020.yaml: vehicle.body: sprung_mass (5000 kg)
    exceeds mass (1000 kg) (given: vehicle.body.sprung_mass:=5000.0)
"""
from __future__ import annotations

import difflib
import functools
from collections.abc import Mapping
from dataclasses import fields
from pathlib import Path
from typing import Any, Callable, Iterable, TypeVar

from .errors import ParameterError
from .schema import iter_quantities

T = TypeVar("T")

#: Where override errors say the values came from.
SOURCE = "ROS parameters"


def quantity_names(parameter_sets: Mapping[str, type]) -> list[str]:
    """Every quantity of each parameter-set class as a dotted name ``prefix + field path``."""
    return [prefix + info.name for prefix, cls in parameter_sets.items() for info, _ in iter_quantities(cls)]


def other_names(parameter_sets: Mapping[str, type]) -> list[str]:
    """The fields of the parameter sets that are no quantity (choices, flags, texts, tables)."""
    def walk(cls: type, prefix: str) -> Iterable[str]:
        for f in fields(cls):
            if f.metadata.get("kind") == "section":
                yield from walk(f.metadata["cls"], f"{prefix}{f.name}.")
            elif f.metadata.get("kind") != "quantity":
                yield prefix + f.name
    return [name for prefix, cls in parameter_sets.items() for name in walk(cls, prefix)]


@functools.lru_cache(maxsize=64)
def _names(parameter_sets: tuple[tuple[str, type], ...]) -> tuple[list[str], frozenset[str]]:
    """(quantity names, other names) of ``parameter_sets`` as items: the same for every variant of a
    sweep, so kept."""
    sets = dict(parameter_sets)
    return quantity_names(sets), frozenset(other_names(sets))


def check_names(overrides: Mapping[str, Any], parameter_sets: Mapping[str, type]) -> None:
    """Refuse a name that is no quantity of ``parameter_sets``, suggesting the closest one."""
    if not overrides:
        return
    valid, fixed = _names(tuple(parameter_sets.items()))
    for name in sorted(overrides):
        if name in fixed:
            raise ParameterError(SOURCE, name, "not a numeric quantity: only those are parameters; "
                                               "change it in the file")
        if name not in valid:
            close = difflib.get_close_matches(name, valid, n=1, cutoff=0.6)
            hint = f"did you mean {close[0]}?" if close else f"none of the {len(valid)} quantities here is close"
            raise ParameterError(SOURCE, name, f"unknown parameter; {hint}")


def apply(data: Mapping[str, Any], updates: Mapping[str, Any]) -> dict[str, Any]:
    """A copy of ``data`` with each dotted key set to its value (a mapping entry keeps its unit); a
    value that is itself an entry (a mapping with ``value``: a scenario's ``parameters``) replaces it.

    The mappings on the way to a changed key are copied, the rest is shared with ``data`` (which
    the loaders only read)."""
    out = dict(data)
    for dotted, value in updates.items():
        *heads, leaf = dotted.split(".")
        node = out
        for head in heads:
            child = node.get(head)
            node[head] = dict(child) if isinstance(child, Mapping) else {}
            node = node[head]
        entry = node.get(leaf)
        if isinstance(value, Mapping):
            node[leaf] = dict(value)
        else:
            node[leaf] = {**entry, "value": value} if isinstance(entry, Mapping) and "value" in entry else value
    return out


def load_overridden(build: Callable[[dict[str, Any], Path], T], data: Mapping[str, Any], file: Path,
                    updates: Mapping[str, Any], key_prefix: str, name_prefix: str = "") -> T:
    """``build(data with updates, file)``; a :class:`ParameterError` is re-raised naming the parameters.

    ``updates`` are keyed as in the file (``body.mass``); ``name_prefix`` + key is the parameter
    name (``vehicle.body.mass``), and ``key_prefix`` is what turns the loader's keys into
    parameter names (the driver's loader already says ``driver.manoeuvre...``: prefix "").
    """
    try:
        return build(apply(data, updates), file)
    except ParameterError as exc:
        key = exc.key if not exc.key.startswith("<") else ""
        key = (key_prefix + key).rstrip(".") or key_prefix.rstrip(".")
        given = {name_prefix + k: v for k, v in updates.items()}
        reason = exc.reason
        if key not in given:  # a cross-field check: say which values were overridden
            reason += " (given: " + ", ".join(f"{k}:={v!r}" for k, v in sorted(given.items())) + ")"
        raise ParameterError(f"{SOURCE} over {exc.file}", key, reason) from None


def under(overrides: Mapping[str, Any], prefix: str) -> dict[str, Any]:
    """The overrides whose name starts with ``prefix``, keyed without it."""
    return {name[len(prefix):]: value for name, value in overrides.items() if name.startswith(prefix)}


__all__ = ["SOURCE", "apply", "check_names", "load_overridden", "other_names", "quantity_names", "under"]
