"""A small YAML emitter laid out the way yaml-cpp (rosbag2's emitter) lays out block YAML.

Maps and sequences in block style, two-space indentation, sequences inside a map indented under
their key, ``~`` for null, ``""`` for the empty string, ``[]`` / ``{}`` for empty collections.  A
string is written plain only when a YAML reader gives the same string back; otherwise it is
double-quoted (JSON escapes are valid YAML), so every reader sees the intended type.
"""
from __future__ import annotations

import json
import re
from typing import Any, List

import yaml

#: the C (libyaml) safe loader where available: same results, ~10x faster on these short strings
LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)

_PLAIN = re.compile(r"[A-Za-z0-9_/.\-][A-Za-z0-9_/.\-+@ ]*")


def scalar(value: Any) -> str:
    if value is None:
        return "~"
    if value is True:
        return "true"
    if value is False:
        return "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return repr(value)
    text = str(value)
    if text and _PLAIN.fullmatch(text) and not text.endswith(" ") and " -" not in text:
        try:
            if yaml.load(text, Loader=LOADER) == text:
                return text
        except yaml.YAMLError:
            pass
    return json.dumps(text, ensure_ascii=False)


def _is_block(value: Any) -> bool:
    return isinstance(value, (dict, list)) and len(value) > 0


def _empty(value: Any) -> str:
    return "{}" if isinstance(value, dict) else "[]" if isinstance(value, list) else scalar(value)


def _map(node: dict, indent: int) -> List[str]:
    pad = " " * indent
    out: List[str] = []
    for key, value in node.items():
        if isinstance(value, dict) and value:
            out.append(f"{pad}{scalar(key)}:")
            out.extend(_map(value, indent + 2))
        elif isinstance(value, list) and value:
            out.append(f"{pad}{scalar(key)}:")
            out.extend(_seq(value, indent + 2))
        else:
            out.append(f"{pad}{scalar(key)}: {_empty(value)}")
    return out


def _seq(node: list, indent: int) -> List[str]:
    pad = " " * indent
    out: List[str] = []
    for item in node:
        if _is_block(item):
            lines = _map(item, indent + 2) if isinstance(item, dict) else _seq(item, indent + 2)
            out.append(pad + "- " + lines[0][indent + 2:])
            out.extend(lines[1:])
        else:
            out.append(f"{pad}- {_empty(item)}")
    return out


def dump(node: Any) -> str:
    """The document for ``node`` without a trailing newline (like ``YAML::Dump``)."""
    if isinstance(node, dict) and node:
        return "\n".join(_map(node, 0))
    if isinstance(node, list) and node:
        return "\n".join(_seq(node, 0))
    return _empty(node)
