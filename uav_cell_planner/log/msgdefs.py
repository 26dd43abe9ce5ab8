"""Full ``ros2msg`` message definitions and type hashes, built the way rosbag2 builds them.

rosbag2 (``rosbag2_cpp``'s local message definition source, formerly the MCAP plugin's
``MessageDefinitionCache``) stores for each type the verbatim text of its ``.msg`` file, then for
every dependency, depth first and in sorted order of the names as written in the ``.msg`` files:
a line of 80 ``=``, a line ``MSG: pkg/Type`` and that type's verbatim text (followed by its own
not yet seen dependencies). This module reproduces that byte for byte from the ``.msg`` files
installed under ``<prefix>/share/<pkg>/msg/``.
"""
from __future__ import annotations

import functools
import json
import os
import re
import sys
from pathlib import Path

#: The delimiter line rosbag2 puts before every dependency.
DELIMITER = "=" * 80 + "\n"

# The regular expressions of rosbag2's message definition source, with the same semantics
# (``^`` only at the start of the text, matches searched from the end of the previous one).
_TYPENAME_RE = re.compile(r"^([a-zA-Z][a-zA-Z0-9_]*)/((?:msg|srv)/)?([a-zA-Z][a-zA-Z0-9_]*)$")
_FIELD_TYPE_RE = re.compile(r"(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+")
_PRIMITIVES = frozenset(
    "bool byte char float32 float64 int8 uint8 int16 uint16 int32 uint32 int64 uint64 string".split()
)


class DefinitionNotFoundError(LookupError):
    """No installed ``.msg`` file for a type name."""


def _prefixes() -> list[Path]:
    """Install prefixes to search: ``AMENT_PREFIX_PATH`` first, then this interpreter's prefix."""
    found = [Path(p) for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    for extra in (sys.prefix, sys.base_prefix):
        if Path(extra) not in found:
            found.append(Path(extra))
    return found


def split_type_name(type_name: str) -> tuple[str, str, str]:
    """``('nav_msgs', 'msg', 'Path')`` for ``nav_msgs/msg/Path`` or ``nav_msgs/Path``."""
    match = _TYPENAME_RE.match(type_name)
    if match is None:
        raise DefinitionNotFoundError(f"type name {type_name!r} is not 'pkg/msg/Type' or 'pkg/Type'")
    return match.group(1), (match.group(2) or "msg/").rstrip("/"), match.group(3)


def interface_file(type_name: str, suffix: str) -> Path:
    """Path of the installed ``share/<pkg>/msg/<Type><suffix>`` file of ``type_name``."""
    package, namespace, name = split_type_name(type_name)
    for prefix in _prefixes():
        candidate = prefix / "share" / package / namespace / f"{name}{suffix}"
        if candidate.is_file():
            return candidate
    raise DefinitionNotFoundError(
        f"no {name}{suffix} of {type_name!r} under share/{package}/{namespace} of {[str(p) for p in _prefixes()]}"
    )


@functools.lru_cache(maxsize=None)
def _msg_text(type_name: str) -> str:
    return interface_file(type_name, ".msg").read_text(encoding="utf-8")


def _dependencies(text: str, package: str) -> list[str]:
    """Non-primitive field types of a ``.msg`` text, as written (``pkg/Type``), sorted like a std::set."""
    deps: set[str] = set()
    for match in _FIELD_TYPE_RE.finditer(text):
        name = match.group(1)
        if name in _PRIMITIVES:
            continue
        deps.add(name if "/" in name else f"{package}/{name}")
    return sorted(deps)


@functools.lru_cache(maxsize=None)
def full_definition(type_name: str) -> str:
    """The complete ``ros2msg`` definition of ``type_name`` (e.g. ``nav_msgs/msg/Path``) as rosbag2 writes it."""
    seen: set[str] = set()

    def append(name: str, depth: int) -> str:
        if depth <= 0:
            raise DefinitionNotFoundError(f"dependencies of {type_name!r} nest deeper than 50 levels")
        text = _msg_text(name)
        result = text
        for dep in _dependencies(text, split_type_name(name)[0]):
            if dep not in seen:
                seen.add(dep)
                result += "\n" + DELIMITER + "MSG: " + dep + "\n" + append(dep, depth - 1)
        return result

    return append(type_name, 50)


@functools.lru_cache(maxsize=None)
def type_hash(type_name: str) -> str:
    """The ``RIHS01_...`` type description hash of ``type_name`` from its installed ``.json``, or ``''``."""
    try:
        data = json.loads(interface_file(type_name, ".json").read_text(encoding="utf-8"))
    except (DefinitionNotFoundError, ValueError, OSError):
        return ""
    full = "/".join(split_type_name(type_name))
    for entry in data.get("type_hashes", []):
        if entry.get("type_name") == full:
            return str(entry.get("hash_string", ""))
    return ""
