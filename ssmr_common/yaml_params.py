"""Read ROS 2 parameter YAML files (``node: ros__parameters: {...}``) without ROS.

The offline runner and the tools read the very files that ``--params-file`` gives the
nodes, and pick a node's values as rclpy does (checked against rclpy in test_params.py):

* a key is a node name pattern: ``ssmr_sim`` (= ``/ssmr_sim``, the node in the root
  namespace only), ``/robot1/ssmr_sim``, ``/**/ssmr_sim`` (any namespace, the ROS
  convention for shipped files), ``/**`` (every node); ``*`` is one name token, ``**`` any
  number of them; a key may also nest namespaces (``robot1: ssmr_sim: ros__parameters``);
* nested mappings under ``ros__parameters`` are dotted parameter names (``a: {b: 1}`` is
  ``a.b``), as rcl flattens them;
* the sections that match are applied wildcard patterns first, in the order in which each
  pattern (as written: ``**`` and ``/**`` are two) first appears across the files, then the
  exact names; a later file's values replace an earlier file's values of the same pattern.

No ROS import here.
"""

from __future__ import annotations

import re
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import yaml

#: Parameters every rclpy node declares itself (or takes from the command line); the
#: offline runner ignores them, the nodes do not report them as unknown.
ROS_BUILTIN_PARAMS = ("use_sim_time", "start_type_description_service")
ROS_BUILTIN_PREFIXES = ("qos_overrides.",)


def is_builtin_param(name: str) -> bool:
    """True for a parameter rclpy handles itself (``use_sim_time``, ``qos_overrides.*``)."""
    return name in ROS_BUILTIN_PARAMS or name.startswith(ROS_BUILTIN_PREFIXES)


def _flatten(params: dict, prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in params.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            out.update(_flatten(value, name + "."))
        else:
            out[name] = value
    return out


def _sections(doc: dict, path: Path, prefix: str = ""):
    """(pattern, parameters) of every ``ros__parameters`` block, namespaces joined."""
    for key, section in doc.items():
        if not isinstance(section, dict):
            raise ValueError(f"parameter file {path}: {prefix}{key} is not a mapping of"
                             " ros__parameters")
        # As rcl keeps it: "**" and "/**" are two patterns (that match the same nodes).
        name = f"{prefix}/{key}" if prefix else str(key)
        if "ros__parameters" in section:
            params = section["ros__parameters"]
            if params is None:
                params = {}
            if not isinstance(params, dict):
                raise ValueError(f"parameter file {path}: {name}.ros__parameters is not a"
                                 " mapping")
            yield name, _flatten(params)
        rest = {k: v for k, v in section.items() if k != "ros__parameters"}
        if rest:
            yield from _sections(rest, path, name)


def pattern_matches(pattern: str, fqn: str) -> bool:
    """Whether the node name pattern ``pattern`` (``/**/ssmr_sim``) matches ``fqn``."""
    parts = []
    for token in pattern.strip("/").split("/"):
        if token == "**":
            parts.append("(?:/[^/]+)*")
        elif token == "*":
            parts.append("/[^/]+")
        else:
            parts.append("/" + re.escape(token))
    return re.fullmatch("".join(parts), fqn) is not None


def fully_qualified(node: str, namespace: str = "/") -> str:
    ns = "/" + namespace.strip("/") if namespace.strip("/") else ""
    return f"{ns}/{node.strip('/')}"


class _Loader(yaml.SafeLoader):
    """PyYAML's safe loader, plus ``!!python/tuple`` read as a list: launch_ros writes its
    temporary parameter files with ``yaml.dump``, tuples tagged so, and rcl takes them."""


_Loader.add_constructor("tag:yaml.org,2002:python/tuple",
                        lambda loader, node: loader.construct_sequence(node))


def read_yaml(path: str | Path) -> Any:
    """The YAML document in ``path``; ValueError with a one-line message if it cannot be read."""
    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError as exc:
        raise ValueError(f"cannot read parameter file {path}: {exc.strerror}") from None
    except UnicodeDecodeError as exc:
        raise ValueError(f"parameter file {path} is not UTF-8 text (byte {exc.start})") from None
    try:
        return yaml.load(text, Loader=_Loader)  # noqa: S506 - a safe loader
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        what = exc.problem or exc.context or "syntax error"
        raise ValueError(f"parameter file {path} is not valid YAML: {what}{where}") from None
    except yaml.YAMLError as exc:
        text = " ".join(str(exc).split())
        raise ValueError(f"parameter file {path} is not valid YAML: {text}") from None
    except RecursionError:
        raise ValueError(f"parameter file {path} is not valid YAML: nested too deeply") from None
    except ValueError as exc:  # e.g. an integer of more than 4300 digits
        raise ValueError(f"parameter file {path}: {exc}") from None


def read_sections(paths: Iterable[str | Path]) -> dict[str, dict[str, Any]]:
    """Pattern -> parameters over ``paths``, in first-appearance order (later files win)."""
    merged: dict[str, dict[str, Any]] = {}
    for path in paths:
        path = Path(path)
        doc = read_yaml(path) or {}
        if not isinstance(doc, dict):
            raise ValueError(f"parameter file {path}: expected a mapping of node names")
        for pattern, params in _sections(doc, path):
            merged.setdefault(pattern, {}).update(params)
    return merged


def load_node_params(paths: list[str | Path], node: str, namespace: str = "/",
                     known: Iterable[str] | None = None) -> dict[str, Any]:
    """Merged ``ros__parameters`` of ``node`` in ``namespace``, as the node would get them.

    ``known``: the node's parameter names. Given, a name that is not among them is left
    out when it comes from a section for every node (``/**``, ``/robot1/*``): it is meant
    for another node. Names from a section of this node (``/**/ssmr_sim``) are all kept,
    so that the caller can refuse a misspelt one. rclpy's own parameters
    (``use_sim_time``, ``qos_overrides.*``) are always left out.
    """
    fqn = fully_qualified(node, namespace)
    name = fqn.rsplit("/", 1)[1]
    keep = None if known is None else set(known)
    sections = read_sections(paths)
    wild = [p for p in sections if "*" in p]
    exact = [p for p in sections if "*" not in p]
    merged: dict[str, Any] = {}
    for pattern in wild + exact:
        if not pattern_matches(pattern, fqn):
            continue
        for_this_node = pattern.rstrip("/").rsplit("/", 1)[-1] == name
        for key, value in sections[pattern].items():
            if is_builtin_param(key):
                continue
            if keep is not None and not for_this_node and key not in keep:
                continue
            merged[key] = value
    return merged
