"""One variant of a sweep as scenario files that ``eps-sim batch`` and ``eps-sim run`` take as they are.

``FILE`` is the scenario; a variant that changes vehicle or controller quantities also gets copies
of those files beside it (``FILE_vehicle.yaml``, ``FILE_controller.yaml``) with the new values, their
units and sources kept, ``source`` saying which sweep variant set them. The export is checked: the
written scenario must load to the same parameter sets as the base with the variant's overrides.
"""
from __future__ import annotations

import dataclasses
import os
from pathlib import Path
from typing import Any

import yaml

from .. import paths
from ..outdir import OutputDirError, check_out_dir
from ..params.errors import ParameterError
from ..params.yamlfile import read_yaml
from ..scenario import Scenario, load_scenario
from .run import SweepError
from .spec import SweepSpec


def _unit(scenario: Scenario, name: str) -> str:
    prefix, _, field_name = name.rpartition(".")
    params = scenario.parameter_sets().get(prefix)
    for f in dataclasses.fields(params) if params is not None else ():
        if f.name == field_name:
            return f.metadata.get("unit", "")
    return ""


def _set(data: dict, keys: list[str], value: float, unit: str, source: str) -> None:
    node = data
    for key in keys[:-1]:
        node = node.setdefault(key, {})
    leaf = node.get(keys[-1])
    if isinstance(leaf, dict) and "value" in leaf:
        leaf.update(value=value, source=source)
        leaf.pop("chosen", None)
    elif isinstance(leaf, dict) or (leaf is None and unit):
        node[keys[-1]] = {"value": value, "unit": unit, "source": source}
    else:
        node[keys[-1]] = value


def export_variant(spec: SweepSpec, variant: int, out_file: Path) -> list[Path]:
    """Write variant ``variant`` of ``spec`` to ``out_file`` (+ changed vehicle/controller copies)."""
    variants = spec.variants()
    if not 0 <= variant < len(variants):
        raise ParameterError(spec.path, "--export", f"no variant {variant} (the sweep has 0..{len(variants) - 1})")
    overrides = variants[variant]
    reference = load_scenario(spec.scenario, overrides)        # a refused value: its ParameterError
    source = f"sweep {spec.name} ({spec.path}), variant {variant}"
    data = read_yaml(spec.scenario)
    stated = data.get("parameters")
    if isinstance(stated, dict):             # the scenario's own values of what the sweep varies: the copies hold them
        for name in overrides:
            stated.pop(name, None)
        if not stated:
            del data["parameters"]
    if spec.duration is not None:
        data.setdefault("timing", {})["duration"] = spec.duration
    files = {"vehicle": None, "controller": None}
    for kind in files:
        if isinstance(data.get(kind), str) and data[kind] != "none":
            files[kind] = paths.resolve(data[kind], spec.scenario).resolve()
            data[kind] = str(files[kind])
    copies: dict[str, dict] = {}
    for name, value in overrides.items():
        kind, _, rest = name.partition(".")
        if kind == "driver":
            _set(data.setdefault("driver", {}), rest.split("."), value, _unit(reference, name), source)
        elif kind == "faults":                      # faults.<i>.<key>: into the i-th entry of the section
            index, _, key = rest.partition(".")
            _set(data["faults"][int(index)], key.split("."), value, _unit(reference, name), source)
        else:
            if kind not in copies:
                copies[kind] = read_yaml(files[kind])
                _absolute_references(copies[kind], files[kind])
            _set(copies[kind], rest.split("."), value, _unit(reference, name), source)
    written = []
    try:        # a directory where the file must be, a file where its directory must be, no right to write: one line
        if out_file.is_dir():
            raise OutputDirError(f"{out_file}: is a directory (the exported scenario is a file: give its name)")
        check_out_dir(out_file.parent)
        out_file.parent.mkdir(parents=True, exist_ok=True)
        for kind, content in copies.items():
            copy = out_file.with_name(f"{out_file.stem}_{kind}.yaml")
            copy.write_text(yaml.safe_dump(content, sort_keys=False), encoding="utf-8")
            data[kind] = copy.name
            written.append(copy)
        data["description"] = f"{data.get('description', '')} -- {source}".strip(" -")
        out_file.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
    except OutputDirError as exc:
        raise SweepError(f"--out {exc}") from None
    except OSError as exc:
        raise SweepError(f"--out {out_file}: cannot be written ({exc.strerror})") from None
    written.insert(0, out_file)
    exported = load_scenario(out_file)
    duration = reference.timing.duration if spec.duration is None else spec.duration
    if _comparable(exported.parameter_sets()) != _comparable(reference.parameter_sets()) \
            or exported.model != reference.model or exported.timing != dataclasses.replace(reference.timing,
                                                                                        duration=duration):
        raise ParameterError(out_file, "<file>", "the exported scenario does not load to the variant's parameters")
    return written


def _comparable(sets: dict[str, Any]) -> dict[str, Any]:
    """Parameter sets with the files they name as real paths (the same file may be named two ways)."""
    out = {}
    for prefix, params in sets.items():
        changes = {f.name: os.path.realpath(getattr(params, f.name)) for f in dataclasses.fields(params)
                   if isinstance(getattr(params, f.name), str) and os.path.isfile(getattr(params, f.name))}
        out[prefix] = dataclasses.replace(params, **changes) if changes else params
    return out


def _absolute_references(data: Any, original: Path) -> None:
    """File names inside a copied file (e.g. a vehicle's ``magic_formula_file``), made absolute so
    that the copy, written elsewhere, names the same files."""
    if isinstance(data, dict):
        for key, value in data.items():
            if isinstance(value, str) and value.endswith((".yaml", ".tir")):
                resolved = paths.resolve(value, original)
                if resolved.is_file():
                    data[key] = str(resolved.resolve())
            else:
                _absolute_references(value, original)
    elif isinstance(data, list):
        for item in data:
            _absolute_references(item, original)
