"""ROS 2 message types without rclpy: names, Python classes, and the `ros2msg` text rosbag2 stores.

The full definition follows rosbag2_cpp's LocalMessageDefinitionSource (Jazzy): the top-level
``.msg`` text verbatim, then each dependency (depth first, in sorted order, each once) after a line
of 80 ``=`` and ``MSG: pkg/Type``. The ``.msg`` files are looked up in ``share/<pkg>/msg/`` under
every ``AMENT_PREFIX_PATH`` entry and under the prefix the message's Python package is installed in,
so bags can be written by processes that never start rclpy (the trainer).
"""
from __future__ import annotations

import functools
import importlib
import importlib.util
import json
import logging
import os
import re
import sys
from pathlib import Path
from typing import Any

from .errors import UnknownMessageTypeError

_log = logging.getLogger(__name__)

SEPARATOR = "=" * 80
_PRIMITIVES = frozenset({
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
    "int32", "uint32", "int64", "uint64", "string", "wstring",
})
# The regex rosbag2 uses for the field types of a .msg text ("foo_msgs/Bar" in "foo_msgs/Bar[] bar").
_MSG_FIELD_TYPE = re.compile(r"(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+")
_TYPE_NAME = re.compile(r"^([a-zA-Z][a-zA-Z0-9_]*)/(?:(msg|srv|action)/)?([a-zA-Z][a-zA-Z0-9_]*)$")


def split_type_name(type_name: str) -> tuple[str, str, str]:
    """``'sensor_msgs/msg/Imu'`` or ``'sensor_msgs/Imu'`` -> ``('sensor_msgs', 'msg', 'Imu')``."""
    match = _TYPE_NAME.match(type_name or "")
    if not match:
        raise UnknownMessageTypeError(
            f"message type {type_name!r} is not a ROS 2 type name (expected 'pkg/msg/Type')")
    return match.group(1), match.group(2) or "msg", match.group(3)


def normalize_type_name(type_name: str) -> str:
    """The canonical ``pkg/msg/Type`` form of a type name."""
    pkg, ns, name = split_type_name(type_name)
    return f"{pkg}/{ns}/{name}"


def type_name_of(message_or_class: Any) -> str:
    """``pkg/msg/Type`` of an rclpy message instance or class (``sensor_msgs.msg.Imu`` -> ...)."""
    cls = message_or_class if isinstance(message_or_class, type) else type(message_or_class)
    module = getattr(cls, "__module__", "") or ""
    parts = module.split(".")
    if len(parts) < 2 or parts[1] not in ("msg", "srv", "action") or not hasattr(cls, "get_fields_and_field_types"):
        raise UnknownMessageTypeError(
            f"{cls.__module__}.{cls.__qualname__} is not a ROS 2 message class; "
            "pass the type name explicitly (e.g. 'sensor_msgs/msg/Imu')")
    return f"{parts[0]}/{parts[1]}/{cls.__name__}"


@functools.lru_cache(maxsize=None)
def message_class(type_name: str) -> type:
    """Import the Python message class of ``type_name`` (no rclpy needed)."""
    pkg, ns, name = split_type_name(type_name)
    try:
        module = importlib.import_module(f"{pkg}.{ns}")
    except ImportError as exc:
        raise UnknownMessageTypeError(
            f"unknown message type {type_name!r}: Python package '{pkg}.{ns}' is not installed ({exc})") from None
    cls = getattr(module, name, None)
    if not isinstance(cls, type):
        raise UnknownMessageTypeError(f"unknown message type {type_name!r}: '{pkg}.{ns}' has no message {name!r}")
    return cls


def _share_dirs(pkg: str) -> list[Path]:
    """Candidate ``share/<pkg>`` directories, in lookup order."""
    prefixes: list[Path] = [Path(p) for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    try:  # the prefix the Python package is installed under: <prefix>/lib/pythonX.Y/site-packages/<pkg>
        spec = importlib.util.find_spec(pkg)
    except (ImportError, ValueError):
        spec = None
    if spec is not None and spec.origin:
        prefixes.append(Path(spec.origin).resolve().parents[4])
    prefixes.append(Path(sys.prefix))
    seen: list[Path] = []
    for prefix in prefixes:
        candidate = prefix / "share" / pkg
        if candidate not in seen:
            seen.append(candidate)
    return seen


def _find_interface_file(type_name: str, suffix: str) -> Path | None:
    pkg, ns, name = split_type_name(type_name)
    for share in _share_dirs(pkg):
        path = share / ns / f"{name}{suffix}"
        if path.is_file():
            return path
    return None


#: ``.msg`` texts of the types the package writes that the PyPI wheels do not ship (no ``tf2_msgs``
#: wheel): used only where no installed ``.msg`` file is found (a full ROS install has its own).
#: Verbatim from ros2/geometry2 (Jazzy) tf2_msgs/msg/TFMessage.msg.
BUNDLED_MSG_TEXT: dict[str, str] = {
    "tf2_msgs/msg/TFMessage": "geometry_msgs/TransformStamped[] transforms\n",
}


@functools.lru_cache(maxsize=None)
def _msg_text(type_name: str) -> str:
    path = _find_interface_file(type_name, ".msg")
    if path is None and normalize_type_name(type_name) in BUNDLED_MSG_TEXT:
        return BUNDLED_MSG_TEXT[normalize_type_name(type_name)]
    if path is None:
        pkg, ns, name = split_type_name(type_name)
        searched = ", ".join(str(d / ns) for d in _share_dirs(pkg))
        raise UnknownMessageTypeError(
            f"no .msg definition for {type_name!r} (looked for {name}.msg in: {searched}); "
            "install the interface package or pass definition= explicitly")
    return path.read_text(encoding="utf-8")


def _dependencies(text: str, package: str) -> list[str]:
    deps: set[str] = set()
    for match in _MSG_FIELD_TYPE.finditer(text):
        field_type = match.group(1)
        if field_type in _PRIMITIVES:
            continue
        deps.add(field_type if "/" in field_type else f"{package}/{field_type}")
    return sorted(deps)


@functools.lru_cache(maxsize=None)
def message_definition(type_name: str) -> str:
    """The complete ``ros2msg`` definition of ``type_name``, as rosbag2 writes it into a schema."""
    seen: set[str] = set()

    def append(name: str, depth: int) -> str:
        if depth <= 0:
            raise UnknownMessageTypeError(f"message definition of {type_name!r} nests too deeply")
        pkg, _, _ = split_type_name(name)
        text = _msg_text(name)
        result = text
        for dep in _dependencies(text, pkg):
            if dep not in seen:
                seen.add(dep)
                result += f"\n{SEPARATOR}\nMSG: {dep}\n" + append(dep, depth - 1)
        return result

    return append(normalize_type_name(type_name), 50)


@functools.lru_cache(maxsize=None)
def type_description_hash(type_name: str) -> str:
    """The ``RIHS01_...`` type hash rosidl generated for ``type_name``, or '' if unavailable."""
    canonical = normalize_type_name(type_name)
    path = _find_interface_file(canonical, ".json")
    if path is None:
        return ""
    try:
        hashes = json.loads(path.read_text(encoding="utf-8")).get("type_hashes", [])
        for entry in hashes:
            if entry.get("type_name") == canonical:
                return str(entry.get("hash_string", ""))
    except (OSError, ValueError, AttributeError) as exc:
        _log.debug("no type hash for %s in %s: %s", canonical, path, exc)
    return ""
