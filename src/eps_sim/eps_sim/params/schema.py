"""Typed parameter sets loaded from YAML, with units, bounds and sources.

Every physical parameter of eps_sim is a field of a frozen dataclass declared with
:func:`quantity`. The field's metadata carries its SI unit, its admissible range and a
one-line description; the same metadata drives the YAML loader (which rejects missing,
unknown, non-numeric, non-finite and out-of-range values) and the ROS parameter
descriptors of the nodes. So a bound is written once, here, next to the field.

A YAML entry is either a bare number (taken in the field's SI unit) or a mapping::

    mass: {value: 1000.0, unit: kg, source: "000 §1.1, M"}

in which ``unit`` must equal the field's unit exactly (no silent conversion) and
``source`` / ``note`` / ``chosen`` / ``standard_error`` (eps-sim fit writes it) are free documentation
the loader keeps out of the model.
"""
from __future__ import annotations

import dataclasses
import math
import typing
from collections.abc import Mapping
from dataclasses import MISSING, dataclass, field, fields, is_dataclass
from pathlib import Path
from typing import Any, Iterator

from .errors import ParameterError
from .yamlfile import memoised_build

#: Keys allowed in the mapping form of a quantity entry besides ``value``.
DOC_KEYS = frozenset({"unit", "source", "note", "chosen", "standard_error"})


@dataclass(frozen=True)
class Bounds:
    """Admissible range of a quantity: ``low < x`` (or ``<=``) and ``x < high`` (or ``<=``)."""

    low: float = -math.inf
    high: float = math.inf
    low_inclusive: bool = True
    high_inclusive: bool = True

    def violation(self, x: float) -> str | None:
        """Return why ``x`` is outside the range, or None when it is inside."""
        if self.low_inclusive and x < self.low:
            return f"must be >= {self.low:g}"
        if not self.low_inclusive and x <= self.low:
            return f"must be > {self.low:g}"
        if self.high_inclusive and x > self.high:
            return f"must be <= {self.high:g}"
        if not self.high_inclusive and x >= self.high:
            return f"must be < {self.high:g}"
        return None

    def admits(self, x: Any) -> Any:
        """Whether ``x`` (a number or an array, element-wise) is inside the range: :meth:`violation` is None."""
        above = x >= self.low if self.low_inclusive else x > self.low
        below = x <= self.high if self.high_inclusive else x < self.high
        return above & below

    def describe(self) -> str:
        lo = "[" if self.low_inclusive else "("
        hi = "]" if self.high_inclusive else ")"
        return f"{lo}{self.low:g}, {self.high:g}{hi}"


def quantity(unit: str, doc: str, *, gt: float | None = None, ge: float | None = None,
             lt: float | None = None, le: float | None = None,
             default: float | object = MISSING) -> Any:
    """Declare a float parameter field with its SI unit, range and description."""
    low, low_inc = -math.inf, True
    high, high_inc = math.inf, True
    if gt is not None:
        low, low_inc = gt, False
    if ge is not None:
        low, low_inc = ge, True
    if lt is not None:
        high, high_inc = lt, False
    if le is not None:
        high, high_inc = le, True
    meta = {"kind": "quantity", "unit": unit, "doc": doc, "bounds": Bounds(low, high, low_inc, high_inc)}
    return field(default=default, metadata=meta)  # type: ignore[arg-type]


def choice(options: tuple[str, ...], doc: str, *, default: str | object = MISSING) -> Any:
    """Declare a string field restricted to ``options``."""
    return field(default=default, metadata={"kind": "choice", "options": options, "doc": doc})


def flag(doc: str, *, default: bool | object = MISSING) -> Any:
    """Declare a boolean field."""
    return field(default=default, metadata={"kind": "flag", "doc": doc})


def text(doc: str, *, default: str | object = MISSING) -> Any:
    """Declare a free-text field (a name, a file path relative to the file that names it)."""
    return field(default=default, metadata={"kind": "text", "doc": doc})


def section(cls: type, doc: str, *, optional: bool = False) -> Any:
    """Declare a nested parameter set (a YAML mapping)."""
    if optional:
        return field(default=None, metadata={"kind": "section", "cls": cls, "doc": doc})
    return field(metadata={"kind": "section", "cls": cls, "doc": doc})


def _is_required(f: dataclasses.Field) -> bool:
    return f.default is MISSING and f.default_factory is MISSING  # type: ignore[misc]


def entry_value(raw: Any, unit: str, file: Path | str, key: str) -> Any:
    """The value of an entry: a bare value, or the ``value`` of a mapping whose unit is checked."""
    if isinstance(raw, Mapping):
        extra = set(raw) - DOC_KEYS - {"value"}
        if extra:
            raise ParameterError(file, key, f"unknown entry field(s) {sorted(extra)}; "
                                            f"allowed: value, {', '.join(sorted(DOC_KEYS))}")
        if "value" not in raw:
            raise ParameterError(file, key, "mapping entry has no 'value'")
        given_unit = raw.get("unit", unit)
        if str(given_unit) != unit:
            raise ParameterError(file, key, f"unit is {given_unit!r}, expected {unit!r}")
        return raw["value"]
    return raw


def parse_quantity(raw: Any, unit: str, bounds: Bounds, file: Path | str, key: str) -> float:
    """Validate one YAML quantity entry and return its value in SI units."""
    raw = entry_value(raw, unit, file, key)
    if isinstance(raw, bool) or not isinstance(raw, (int, float)):
        raise ParameterError(file, key, f"not a number: {raw!r}")
    value = float(raw)
    if not math.isfinite(value):
        raise ParameterError(file, key, f"not finite: {value!r}")
    why = bounds.violation(value)
    if why:
        raise ParameterError(file, key, f"{why} {unit} (got {value:g})")
    return value


T = typing.TypeVar("T")


def load_section(cls: type[T], data: Any, file: Path | str, prefix: str = "") -> T:
    """Build the parameter dataclass ``cls`` from a YAML mapping, validating every entry."""
    where = prefix.rstrip(".") or "<top level>"
    if not isinstance(data, Mapping):
        raise ParameterError(file, where, f"expected a mapping, got {type(data).__name__}")
    known = {f.name: f for f in fields(cls)}  # type: ignore[arg-type]
    unknown = sorted(set(data) - set(known))
    if unknown:
        raise ParameterError(file, f"{prefix}{unknown[0]}" if prefix else unknown[0],
                             f"unknown key; known keys: {', '.join(sorted(known))}")
    values: dict[str, Any] = {}
    for name, f in known.items():
        key = f"{prefix}{name}"
        if name not in data:
            if _is_required(f):
                raise ParameterError(file, key, "missing")
            continue
        raw = data[name]
        kind = f.metadata.get("kind")
        if kind == "quantity":
            values[name] = parse_quantity(raw, f.metadata["unit"], f.metadata["bounds"], file, key)
        elif kind == "choice":
            if raw not in f.metadata["options"]:
                raise ParameterError(file, key, f"must be one of {list(f.metadata['options'])} (got {raw!r})")
            values[name] = raw
        elif kind == "flag":
            if not isinstance(raw, bool):
                raise ParameterError(file, key, f"must be true or false (got {raw!r})")
            values[name] = raw
        elif kind == "text":
            if not isinstance(raw, str) or not raw:
                raise ParameterError(file, key, f"must be a non-empty string (got {raw!r})")
            values[name] = raw
        elif kind == "section":
            if raw is None and not _is_required(f):
                continue
            values[name] = _nested_section(raw, file, cls=f.metadata["cls"], prefix=f"{key}.")
        else:  # a plain field without schema metadata: a programming error, not a user error
            raise TypeError(f"{cls.__name__}.{name} has no schema metadata")
    try:
        obj = cls(**values)
    except ParameterError:
        raise
    except (ValueError, TypeError) as exc:  # cross-field checks in __post_init__
        raise ParameterError(file, where, str(exc)) from None
    check = getattr(obj, "validate", None)
    if check is not None:
        try:
            check()
        except ParameterError:
            raise
        except CrossFieldError as exc:
            raise ParameterError(file, f"{prefix}{exc.key}", str(exc)) from None
        except ValueError as exc:
            raise ParameterError(file, where, str(exc)) from None
    return obj


@memoised_build
def _nested_section_memoised(data: Any, file: Path | str, *, cls: type, prefix: str) -> Any:
    return load_section(cls, data, file, prefix)


def _nested_section(data: Any, file: Path | str, *, cls: type, prefix: str) -> Any:
    """A section inside a section: checked once for the same data (a sweep's variants change one
    or two sections of a file and share the others), if its class is immutable (frozen)."""
    params = getattr(cls, "__dataclass_params__", None)
    if params is not None and params.frozen:
        return _nested_section_memoised(data, file, cls=cls, prefix=prefix)
    return load_section(cls, data, file, prefix)


class CrossFieldError(ValueError):
    """A ``validate`` check that fails on one key of the set (``suspension``): the loader's error names
    that key, not the whole set."""

    def __init__(self, key: str, reason: str) -> None:
        super().__init__(reason)
        self.key = key


@dataclass(frozen=True)
class QuantityInfo:
    """One flattened quantity of a parameter set, for ROS parameter declaration."""

    name: str
    unit: str
    doc: str
    bounds: Bounds


def iter_quantities(cls_or_obj: Any, prefix: str = "") -> Iterator[tuple[QuantityInfo, float | None]]:
    """Yield every quantity of a (possibly nested) parameter set with its value (None for a class)."""
    obj = None if isinstance(cls_or_obj, type) else cls_or_obj
    cls = cls_or_obj if obj is None else type(obj)
    for f in fields(cls):
        kind = f.metadata.get("kind")
        name = f"{prefix}{f.name}"
        if kind == "quantity":
            yield (QuantityInfo(name, f.metadata["unit"], f.metadata["doc"], f.metadata["bounds"]),
                   None if obj is None else getattr(obj, f.name))
        elif kind == "section":
            child = f.metadata["cls"] if obj is None else getattr(obj, f.name)
            if child is not None:
                yield from iter_quantities(child, f"{name}.")


def to_plain(obj: Any) -> Any:
    """A parameter set as plain YAML-able data (bare SI numbers), e.g. for bag metadata."""
    names = _FIELD_NAMES.get(type(obj))
    if names is None:
        names = _FIELD_NAMES[type(obj)] = tuple(f.name for f in fields(obj)) \
            if is_dataclass(obj) and not isinstance(obj, type) else False
    if names is False:
        return obj
    return {name: to_plain(getattr(obj, name)) for name in names}


#: The field names of each dataclass :func:`to_plain` met (False for any other type): a sweep's analysis
#: converts every variant's vehicle, and looking the fields up each time (29 us a vehicle) was 14 % of it.
_FIELD_NAMES: dict[type, Any] = {}
