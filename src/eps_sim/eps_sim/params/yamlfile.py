"""Reading YAML files with errors that name the file, and numbers as a person writes them.

PyYAML follows YAML 1.1, which reads ``1e9`` and ``2.5E-3`` (no dot, or no exponent sign) as
strings; :class:`NumberLoader` reads them as floats, as YAML 1.2 does (everything else is the
safe loader's). Every config file of eps_sim is read through it.
"""
from __future__ import annotations

import functools
import math
import pickle
import re
from pathlib import Path
from typing import Any, Callable, TypeVar

import yaml

from .errors import ParameterError

T = TypeVar("T")

FLOAT_TAG = "tag:yaml.org,2002:float"
MERGE_TAG = "tag:yaml.org,2002:merge"
#: YAML 1.2 floats (a dot or an exponent, the exponent's sign optional), YAML 1.1's sexagesimal
#: and special values; a plain integer never matches (the int resolver takes it).
FLOAT_PATTERN = re.compile(r"""^(?:
     [-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+
    |[-+]?(?:[0-9][0-9_]*)\.[0-9_]*
    |[-+]?\.[0-9][0-9_]*(?:[eE][-+]?[0-9]+)?
    |[-+]?[0-9][0-9_]*(?::[0-5]?[0-9])+\.[0-9_]*
    |[-+]?\.(?:inf|Inf|INF)
    |\.(?:nan|NaN|NAN))$""", re.VERBOSE)


#: libyaml's parser where PyYAML was built with it (the same documents, ~5x faster: every node
#: process reads its scenario's files at start-up); the resolver and constructor stay PyYAML's
_SAFE_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


class NumberLoader(_SAFE_LOADER):
    """The safe loader with YAML 1.2's floats (``1e9``, ``1.5E-3``, ``-2e+5``), refusing a key written
    twice in one mapping (YAML forbids it; PyYAML would keep the last value, silently: a value edited
    in one place and still set below would be read as if the edit never happened)."""

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict:
        first_at: dict[Any, yaml.Mark] = {}
        for key_node, _ in node.value:
            if key_node.tag == MERGE_TAG:      # ``<<: *anchor``: the anchored keys are defaults, overridable
                continue
            key = self.construct_object(key_node, deep=True)
            try:
                first = first_at.setdefault(key, key_node.start_mark)
            except TypeError:                  # an unhashable key: the safe constructor refuses it
                continue
            if first is not key_node.start_mark:
                raise yaml.constructor.ConstructorError(
                    "while constructing a mapping", node.start_mark,
                    f"the key {key!r} appears twice (first on line {first.line + 1})", key_node.start_mark)
        return super().construct_mapping(node, deep=deep)


NumberLoader.yaml_implicit_resolvers = {
    first: [(tag, regexp) for tag, regexp in resolvers if tag != FLOAT_TAG]
    for first, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()}
NumberLoader.add_implicit_resolver(FLOAT_TAG, FLOAT_PATTERN, list("-+0123456789."))


def parse_yaml(text: str) -> Any:
    """YAML text -> data, with :class:`NumberLoader` (raises ``yaml.YAMLError``); the data is the
    caller's to change (a copy of what the last parse of the same text gave, if kept)."""
    return _parse_cached(text)


#: Texts most recently parsed, and their data pickled: a sweep loads the same few files for every
#: variant, and parsing is most of a scenario's load time. Keyed by the text itself (read each
#: time), so an edited file is parsed anew; each caller gets its own copy (unpickled: one C call,
#: where a copy in Python cost a fifth of a variant's load).
_PARSED: dict[str, bytes] = {}
_PARSED_LIMIT = 64


def _parse_cached(text: str) -> Any:
    kept = _PARSED.get(text)
    if kept is None:
        data = yaml.load(text, Loader=NumberLoader)  # noqa: S506 - a SafeLoader subclass
        if len(_PARSED) >= _PARSED_LIMIT:
            _PARSED.clear()
        _PARSED[text] = pickle.dumps(data, protocol=pickle.HIGHEST_PROTOCOL)
        return data
    return pickle.loads(kept)  # noqa: S301 - our own pickle of parsed YAML, never read from outside


def yaml_error_text(exc: yaml.YAMLError, with_line: bool = True) -> str:
    """What a YAML parser refused, on one line: the problem and (``with_line``) where, e.g. "did not find
    expected ',' or ']' (line 2, column 1)" (PyYAML's own text spans several lines, quoting the source)."""
    problem = getattr(exc, "problem", None)
    if problem is None:          # a reader error (a control character, bad UTF-8): its text has the position
        return " ".join(str(exc).split())
    mark = getattr(exc, "problem_mark", None)
    where = f" (line {mark.line + 1}, column {mark.column + 1})" if with_line and mark is not None else ""
    return " ".join(f"{problem}{where}".split())


def read_yaml(path: str | Path) -> Any:
    """Load a YAML file; a missing, unreadable or malformed file is a :class:`ParameterError`."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ParameterError(p, "<file>", "no such file") from None
    except OSError as exc:
        raise ParameterError(p, "<file>", f"cannot read: {exc.strerror or exc}") from None
    except UnicodeDecodeError as exc:
        raise ParameterError(p, "<file>", f"not UTF-8 text ({exc.reason} at byte {exc.start})") from None
    try:
        data = parse_yaml(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}" if mark is not None else "<file>"
        raise ParameterError(p, where, f"invalid YAML: {yaml_error_text(exc, with_line=False)}") from None
    if data is None:
        raise ParameterError(p, "<file>", "file is empty")
    return data


def memoised_build(build: Callable[..., T]) -> Callable[..., T]:
    """``build(data, origin, **options)`` (a loader of parsed YAML whose result is immutable and
    depends on nothing else: no other file) memoised by the data (pickled), ``origin`` and the options:
    a sweep builds the same controller file, and each variant's vehicle and driver sections several
    times. A refused ``data`` raises every time (nothing is kept)."""
    kept: dict[tuple, T] = {}

    @functools.wraps(build)
    def memoised(data: Any, origin: Any = "<mapping>", **options: Any) -> T:
        try:   # the data as bytes: equal for equal data in the same order (pickle is C, repr ~4x slower)
            key = (pickle.dumps(data, protocol=pickle.HIGHEST_PROTOCOL), str(origin), *sorted(options.items()))
        except (pickle.PicklingError, TypeError, AttributeError):
            return build(data, origin, **options)
        result = kept.get(key)
        if result is None:
            result = build(data, origin, **options)
            if len(kept) >= _PARSED_LIMIT:
                kept.clear()
            kept[key] = result
        return result
    return memoised


def read_mapping(path: str | Path, keys: set[str]) -> dict:
    """:func:`read_yaml` of a file whose top level is a mapping with only ``keys``."""
    data = read_yaml(path)
    if not isinstance(data, dict):
        raise ParameterError(path, "<top level>", "expected a mapping")
    unknown = sorted(set(data) - keys)
    if unknown:
        raise ParameterError(path, unknown[0], f"unknown key; known keys: {', '.join(sorted(keys))}")
    return data


def optional_mapping(data: dict, key: str, path: str | Path) -> dict:
    """The section ``key`` of a file's ``data``: a mapping, {} when absent or null; anything else (a
    list, a number, false) is an error naming it, not the defaults."""
    value = data.get(key)
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise ParameterError(path, key, f"expected a mapping, got {type(value).__name__} {value!r}")
    return value


def whole_number(value: Any) -> int | None:
    """``value`` as an int if it is a whole number as a person writes one (``5000``, ``1e4``, ``2.0``:
    YAML reads the last two as floats), else None (a bool, a fraction, NaN or inf, a string)."""
    if isinstance(value, bool):
        return None
    if isinstance(value, int):
        return value
    if isinstance(value, float) and value.is_integer():
        return int(value)
    return None


def finite_number(value: Any, path: str | Path, key: str, *, low: float = -math.inf) -> float:
    """``value`` as a float: a finite number (not a bool), at least ``low``; else an error naming ``key``."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value < low:
        bound = f" >= {low:g}" if low > -math.inf else ""
        raise ParameterError(path, key, f"must be a finite number{bound} (got {value!r})")
    return float(value)
