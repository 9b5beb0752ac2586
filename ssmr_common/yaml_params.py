"""Read ROS 2 parameter YAML files (``node: ros__parameters: {...}``) without ROS.

The offline runner and the tools read the very files that ``--params-file`` gives the
nodes, with the same precedence: later files override earlier ones, and a ``/**``
wildcard section applies to every node.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml


def read_yaml(path: str | Path) -> Any:
    """The YAML document in ``path``; ValueError with a one-line message if it cannot be read."""
    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError as exc:
        raise ValueError(f"cannot read parameter file {path}: {exc.strerror}") from None
    except UnicodeDecodeError as exc:
        raise ValueError(f"parameter file {path} is not UTF-8 text (byte {exc.start})") from None
    try:
        return yaml.safe_load(text)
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


def load_node_params(paths: list[str | Path], node: str) -> dict[str, Any]:
    """Merged ``ros__parameters`` of ``node`` (by its name, with or without namespace)."""
    merged: dict[str, Any] = {}
    for path in paths:
        doc = read_yaml(path) or {}
        if not isinstance(doc, dict):
            raise ValueError(f"parameter file {path}: expected a mapping of node names")
        for key in ("/**", "**", node, "/" + node):
            section = doc.get(key)
            if isinstance(section, dict):
                params = section.get("ros__parameters", {})
                if not isinstance(params, dict):
                    raise ValueError(f"parameter file {path}: {key}.ros__parameters is not a mapping")
                merged.update(params)
    return merged
