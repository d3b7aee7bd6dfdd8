"""Message definitions (MCAP ``ros2msg`` schemas) and type hashes (``RIHS01_...``) for a type name.

**Schema text.**  :func:`message_definition` builds the text exactly the way rosbag2 Jazzy's
``LocalMessageDefinitionSource::get_full_text`` does: the root type's ``.msg`` file verbatim
(comments included), then for every dependency not yet emitted -- depth first, each type's
dependencies in sorted order, found by rosbag2's field-type regex -- a blank line, a line of 80
``=``, ``MSG: pkg/Type`` and that file verbatim.  If no ``.msg`` file exists the same is done with
``.idl`` files (encoding ``ros2idl``, root prefixed by its own delimiter).  Files are looked up
in ``<prefix>/share/<pkg>/<msg|srv|action>/`` for every prefix on ``AMENT_PREFIX_PATH`` and for
``sys.prefix`` (where the Jazzy wheels install them); ``sources=`` supplies texts directly
(e.g. the ``type_sources`` a node's ``~/get_type_description`` service returns for types not
installed here).  As a last resort the definition is generated from the rosbags Jazzy
typestore (valid ``ros2msg``, but without comments).

**Type hash.**  :func:`type_hash` reads the hash rosidl computed at build time from
``share/<pkg>/msg/<Type>.json`` (the same value the type support reports to the graph, i.e.
``TopicEndpointInfo.topic_type_hash``), falling back to rosbags' RIHS01 implementation.
"""
from __future__ import annotations

import json
import os
import re
import sys
from functools import lru_cache
from pathlib import Path
from typing import Callable, Dict, List, Mapping, Optional, Tuple

from .errors import BagError

SEPARATOR = "=" * 80 + "\n"

# rosbag2_cpp local_message_definition_source.cpp
_MSG_FIELD_TYPE = re.compile(r"(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+")
_IDL_INCLUDE = re.compile(r"(?:^|\n)#include\s+(?:\"|<)([a-zA-Z0-9_/]+)\.idl(?:\"|>)")
_PRIMITIVES = {"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
               "int32", "uint32", "int64", "uint64", "string"}
_ROS_NAME = r"[a-zA-Z][a-zA-Z0-9_]*"
_TYPE2 = re.compile(rf"^({_ROS_NAME})/({_ROS_NAME})$")
_TYPE3 = re.compile(rf"^({_ROS_NAME})/({_ROS_NAME})/({_ROS_NAME})$")
_MAX_DEPTH = 50

#: loader(package, namespace, type name, extension ".msg"/".idl") -> file text or None
Loader = Callable[[str, str, str, str], Optional[str]]


def split_type(typename: str) -> Tuple[str, str, str]:
    """``pkg/msg/Type`` or ``pkg/Type`` -> (pkg, namespace, Type)."""
    m = _TYPE2.match(typename)
    if m:
        return m.group(1), "msg", m.group(2)
    m = _TYPE3.match(typename)
    if m:
        return m.group(1), m.group(2), m.group(3)
    raise BagError(f"not a ROS type name: {typename!r} (expected 'pkg/msg/Type')")


def full_type(typename: str) -> str:
    """``pkg/Type`` -> ``pkg/msg/Type`` (unchanged if already three parts)."""
    pkg, ns, name = split_type(typename)
    return f"{pkg}/{ns}/{name}"


def share_prefixes() -> List[Path]:
    prefixes: List[Path] = []
    for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        if p:
            prefixes.append(Path(p))
    for p in (sys.prefix, sys.base_prefix):
        if Path(p) not in prefixes:
            prefixes.append(Path(p))
    return prefixes


@lru_cache(maxsize=None)
def _find_share_file(pkg: str, ns: str, name: str, ext: str, prefixes: Tuple[str, ...]) -> Optional[str]:
    for prefix in prefixes:
        path = Path(prefix, "share", pkg, ns, name + ext)
        if path.is_file():
            return str(path)
    return None


def local_file(pkg: str, ns: str, name: str, ext: str) -> Optional[Path]:
    found = _find_share_file(pkg, ns, name, ext, tuple(str(p) for p in share_prefixes()))
    return Path(found) if found else None


def local_loader(pkg: str, ns: str, name: str, ext: str) -> Optional[str]:
    path = local_file(pkg, ns, name, ext)
    if path is None:
        return None
    # rosbag2 reads the file as bytes into a std::string: keep it byte-exact (no newline mapping)
    return path.read_bytes().decode("utf-8")


def sources_loader(sources: Mapping[str, str]) -> Loader:
    """A loader over ``{type name: text}`` (names as ``pkg/msg/Type`` or ``pkg/Type``; for IDL
    texts key them ``pkg/msg/Type.idl``).  A text without a final newline gets one: the
    ``~/get_type_description`` service strips it, the installed files (what rosbag2 reads) have it."""
    table: Dict[Tuple[str, str, str, str], str] = {}
    for key, text in sources.items():
        ext = ".idl" if key.endswith(".idl") else ".msg"
        pkg, ns, name = split_type(key[:-4] if key.endswith((".idl", ".msg")) else key)
        table[(pkg, ns, name, ext)] = text if text.endswith("\n") or not text else text + "\n"
    return lambda pkg, ns, name, ext: table.get((pkg, ns, name, ext))


def message_definition_from_type_sources(typename: str, type_sources) -> Tuple[str, str]:
    """(encoding, schema text) from the ``type_sources`` of a ``GetTypeDescription`` response
    (objects with ``type_name``, ``encoding`` ("msg"/"idl"), ``raw_file_contents``) -- for types
    of external nodes that are not installed on the recorder's machine.  Only those texts are
    used (no installed files, no fallback)."""
    sources = {}
    for s in type_sources:
        if s.encoding == "msg":
            sources[s.type_name] = s.raw_file_contents
        elif s.encoding == "idl":
            sources[s.type_name + ".idl"] = s.raw_file_contents
    return message_definition(typename, sources=sources, loader=lambda *a: None, fallback=False)


def _dependencies(fmt: str, text: str, package: str) -> List[str]:
    deps = set()
    if fmt == "msg":
        for m in _MSG_FIELD_TYPE.finditer(text):
            t = m.group(1)
            if t in _PRIMITIVES:
                continue
            deps.add(t if "/" in t else f"{package}/{t}")
    else:
        deps.update(m.group(1) for m in _IDL_INCLUDE.finditer(text))
    return sorted(deps)           # std::set<std::string> iteration order


class _NotFound(Exception):
    pass


def _full_text(root: str, fmt: str, loader: Loader) -> str:
    ext = "." + fmt
    seen = set()

    def load(typename: str) -> Tuple[str, str]:
        pkg, ns, name = split_type(typename)
        text = loader(pkg, ns, name, ext)
        if text is None:
            raise _NotFound(typename)
        return text, pkg

    def append(typename: str, depth: int) -> str:
        if depth <= 0:
            raise BagError(f"reached max recursion depth resolving definition of {root}")
        text, pkg = load(typename)
        out = [text]
        for dep in _dependencies(fmt, text, pkg):
            if dep not in seen:
                seen.add(dep)
                out.append("\n" + SEPARATOR + ("MSG: " if fmt == "msg" else "IDL: ") + dep + "\n")
                out.append(append(dep, depth - 1))
        return "".join(out)

    if fmt == "msg":
        return append(root, _MAX_DEPTH)
    return SEPARATOR + "IDL: " + root + "\n" + append(root, _MAX_DEPTH)


def message_definition(typename: str, *, sources: Optional[Mapping[str, str]] = None,
                       loader: Optional[Loader] = None, fallback: bool = True) -> Tuple[str, str]:
    """(schema encoding, schema text) for ``typename`` as rosbag2 Jazzy writes it.

    :param sources: texts to use instead of (before) the installed files, see :func:`sources_loader`.
    :param loader: a custom loader (overrides the installed-file lookup).
    :param fallback: allow the rosbags typestore fallback for types with no files.
    :raises BagError: the type (or one of its dependencies) cannot be found.
    """
    split_type(typename)
    loaders: List[Loader] = []
    if sources:
        loaders.append(sources_loader(sources))
    loaders.append(loader or local_loader)

    def chained(pkg, ns, name, ext):
        for f in loaders:
            text = f(pkg, ns, name, ext)
            if text is not None:
                return text
        return None

    missing = None
    for fmt, encoding in (("msg", "ros2msg"), ("idl", "ros2idl")):
        try:
            return encoding, _full_text(typename, fmt, chained)
        except _NotFound as exc:
            missing = str(exc)
    if fallback:
        store = jazzy_typestore()
        name = full_type(typename)
        if name in store.fielddefs:
            text, _ = store.generate_msgdef(name, ros_version=2)
            return "ros2msg", text
    raise BagError(f"no message definition for {typename} (missing {missing}: not under "
                   f"share/ of {[str(p) for p in share_prefixes()]} and not a standard Jazzy type); "
                   f"pass msgdef= (e.g. from the publisher's ~/get_type_description type_sources)")


@lru_cache(maxsize=1)
def jazzy_typestore():
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_JAZZY)


def type_hash(typename: str, *, msgdef: Optional[str] = None) -> str:
    """``RIHS01_<sha256>`` of ``typename`` (see module doc for the sources, in order).

    :param msgdef: a ``ros2msg`` definition to hash when the type is neither installed here nor
        a standard Jazzy type (it is registered in a private rosbags typestore).
    """
    pkg, ns, name = split_type(typename)
    full = f"{pkg}/{ns}/{name}"
    path = local_file(pkg, ns, name, ".json")
    if path is not None:
        try:
            doc = json.loads(path.read_text(encoding="utf-8"))
            for entry in doc.get("type_hashes", []):
                if entry.get("type_name") == full and str(entry.get("hash_string", "")).startswith("RIHS01_"):
                    return entry["hash_string"]
        except (OSError, ValueError):
            pass
    store = jazzy_typestore()
    if full in store.fielddefs and msgdef is None:
        return store.hash_rihs01(full)
    if msgdef is not None:
        return _hash_from_msgdef(full, msgdef)
    raise BagError(f"cannot compute the type hash of {full}: not installed here and not a standard "
                   f"Jazzy type; pass type_hash= (TopicEndpointInfo.topic_type_hash) or msgdef=")


def _hash_from_msgdef(full: str, msgdef: str) -> str:
    from rosbags.typesys import Stores, get_types_from_idl, get_types_from_msg, get_typestore

    store = get_typestore(Stores.EMPTY)
    if msgdef.startswith(SEPARATOR + "IDL: "):
        types = {}
        for part in msgdef.split(SEPARATOR)[1:]:
            types.update(get_types_from_idl(part.split("\n", 1)[1]))
    else:
        types = get_types_from_msg(msgdef, full)
    store.register(types)
    return store.hash_rihs01(full)


def type_info(typename: str, *, msgdef: Optional[str] = None, encoding: Optional[str] = None,
              type_hash_value: Optional[str] = None) -> Tuple[str, str, str, str]:
    """(full type name, schema encoding, schema text, type hash), each given or computed."""
    full = full_type(typename)
    if msgdef is None:
        encoding, msgdef = message_definition(full)
    elif encoding is None:
        encoding = "ros2idl" if msgdef.startswith(SEPARATOR + "IDL: ") else "ros2msg"
    if type_hash_value is None:
        try:
            type_hash_value = type_hash(full)
        except BagError:
            try:
                type_hash_value = type_hash(full, msgdef=msgdef)
            except Exception as exc:              # rosbags parse errors
                raise BagError(f"cannot compute the type hash of {full} from its definition ({exc}); "
                               f"pass type_hash=") from exc
    return full, encoding, msgdef, type_hash_value
