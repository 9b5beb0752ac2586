"""Parameter sets of offline runs: the files' values plus ``NODE.NAME[i]`` overrides.

One notation for ``--set``, ``--sweep`` and the tuner's space: ``ssmr_controller.gamma``,
``ssmr_sim.seed``, a bare ``gamma`` (the controller, the old ``--sweep gamma=...`` form),
and ``ssmr_controller.psi0[1]`` for one element of a list parameter. Every value is checked
against the node's parameter spec (the same ranges the nodes enforce), so a bad value is
refused here with the message the node would give. No ROS import.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from ssmr_common.params import ParameterError, Spec
from ssmr_common.yaml_params import load_node_params
from ssmr_control.params import CONTROLLER_SPEC, ControllerParams
from ssmr_sim.params import SIM_SPEC, SimParams

CONTROLLER, SIM = "ssmr_controller", "ssmr_sim"
SPECS: dict[str, Spec] = {CONTROLLER: CONTROLLER_SPEC, SIM: SIM_SPEC}
_KEY = re.compile(r"^(?:(?P<node>[A-Za-z_]\w*)\.)?(?P<name>[A-Za-z_]\w*)(?:\[(?P<index>\d+)\])?$")


@dataclass(frozen=True, order=True)
class Key:
    """A parameter of one node, or one element of a list parameter (``index``)."""

    node: str
    name: str
    index: int | None = None

    def __str__(self) -> str:
        return f"{self.node}.{self.name}" + ("" if self.index is None else f"[{self.index}]")

    @property
    def param(self):
        return SPECS[self.node][self.name]

    def check(self, value: Any) -> Any:
        """``value`` converted to this parameter's (or element's) type; ParameterError if bad.

        Strings that read as numbers are taken as numbers for numeric parameters: YAML 1.1
        reads ``1e-3`` (no dot) as a string, and a command line has no other way to say it.
        """
        p = self.param
        if self.index is not None:
            default = list(p.check(p.default))
            default[self.index] = _number(value)
            return p.check(default)[self.index]
        if p.kind in ("float", "int"):
            value = _number(value)
        elif p.kind == "float_list" and isinstance(value, (list, tuple)):
            value = [_number(v) for v in value]
        return p.check(value)


def _number(value: Any) -> Any:
    if isinstance(value, str):
        try:
            f = float(value)
        except ValueError:
            return value
        return int(f) if f.is_integer() and "." not in value and "e" not in value.lower() else f
    return value


def parse_key(text: str) -> Key:
    """``NODE.NAME`` or ``NODE.NAME[i]`` (``NAME`` alone: the controller) as a :class:`Key`."""
    m = _KEY.match(text.strip())
    if not m:
        raise ParameterError(text, "expected NODE.NAME or NODE.NAME[i], e.g. "
                                   "ssmr_controller.gamma or ssmr_controller.psi0[1]")
    node, name, index = m["node"] or CONTROLLER, m["name"], m["index"]
    if node not in SPECS:
        raise ParameterError(text, "expected ssmr_controller.NAME or ssmr_sim.NAME")
    spec = SPECS[node]
    if name not in spec.params:
        raise ParameterError(text, f"unknown parameter of {node} (known: {', '.join(spec.params)})")
    if index is None:
        return Key(node, name)
    p = spec[name]
    if p.kind != "float_list":
        raise ParameterError(text, f"{node}.{name} is not a list, it takes no [index]")
    i = int(index)
    if p.length is not None and i >= p.length:
        raise ParameterError(text, f"index out of range: {node}.{name} has {p.length} elements")
    return Key(node, name, i)


def plain(value: Any) -> Any:
    """Tuples as lists (YAML, JSON and Arrow want lists)."""
    if isinstance(value, tuple):
        return [plain(v) for v in value]
    return value


def parse_assignment(text: str, option: str = "--set") -> tuple[Key, Any]:
    """``NODE.NAME=VALUE`` (the value read as YAML), checked."""
    key, sep, value = text.partition("=")
    if not sep:
        raise ParameterError(text, f"{option} expects NODE.NAME=VALUE")
    k = parse_key(key)
    return k, k.check(yaml.safe_load(value))


@dataclass(frozen=True)
class BaseParams:
    """The merged ``ros__parameters`` of both nodes as the files give them (not yet checked)."""

    controller: Mapping[str, Any]
    sim: Mapping[str, Any]

    @classmethod
    def load(cls, paths: list[str | Path]) -> BaseParams:
        return cls(load_node_params(paths, CONTROLLER, known=CONTROLLER_SPEC.params),
                   load_node_params(paths, SIM, known=SIM_SPEC.params))

    def merged(self, overrides: Mapping[Key | str, Any] | None = None
               ) -> tuple[dict[str, Any], dict[str, Any]]:
        """Copies of both dicts with ``overrides`` applied; an element key edits its list."""
        out = {CONTROLLER: dict(self.controller), SIM: dict(self.sim)}
        for key, value in (overrides or {}).items():
            k = key if isinstance(key, Key) else parse_key(key)
            d = out[k.node]
            if k.index is None:
                d[k.name] = value
            else:
                p = k.param
                current = list(d.get(k.name, p.default))
                if p.length is not None and len(current) != p.length:
                    # Let the spec name the malformed list from the file.
                    p.check(current)
                current[k.index] = value
                d[k.name] = current
        return out[CONTROLLER], out[SIM]

    def build(self, overrides: Mapping[Key | str, Any] | None = None
              ) -> tuple[ControllerParams, SimParams]:
        """Validated (ControllerParams, SimParams); ParameterError names the bad parameter."""
        ctrl, sim = self.merged(overrides)
        return ControllerParams.from_dict(ctrl), SimParams.from_dict(sim)

    def build_node(self, node: str, overrides: Mapping[Key | str, Any] | None = None):
        """Only ``node``'s object (a sweep checks each node's combinations on their own)."""
        ctrl, sim = self.merged(overrides)
        return ControllerParams.from_dict(ctrl) if node == CONTROLLER else SimParams.from_dict(sim)

    def full(self, overrides: Mapping[Key | str, Any] | None = None
             ) -> dict[str, dict[str, Any]]:
        """Every parameter of both nodes (spec defaults, the files, ``overrides``), checked."""
        ctrl, sim = self.merged(overrides)
        self.build(overrides)  # the cross-parameter checks too
        return {node: {k: plain(v) for k, v in SPECS[node].validate(d).items()}
                for node, d in ((CONTROLLER, ctrl), (SIM, sim))}


def node_sections(paths: list[str | Path]) -> dict[str, str]:
    """The section key each node has in the files (``ssmr_controller``, ``/**/ssmr_controller``
    or a namespaced ``/robot1/ssmr_controller``), so that a file written back is keyed alike.

    A node the files do not name gets the other node's style; plain names if neither is named.
    """
    found: dict[str, str] = {}
    for path in paths:
        try:
            doc = yaml.safe_load(Path(path).read_text()) or {}
        except (OSError, yaml.YAMLError):
            continue
        if not isinstance(doc, dict):
            continue
        for key in doc:
            if not isinstance(key, str):
                continue
            for node in SPECS:
                if key == node or key.endswith("/" + node):
                    found.setdefault(node, key)
    # The prefix ("", "/", "/**/", "/robot1/") of a node that is named, for one that is not.
    prefix = next((key[: -len(node)] for node, key in found.items()), "")
    return {node: found.get(node, prefix + node) for node in SPECS}


def params_yaml(full: Mapping[str, Mapping[str, Any]], sections: Mapping[str, str],
                header: str = "") -> str:
    """A ROS 2 parameter file (``--params-file``) of both nodes, keyed by ``sections``."""
    doc = {sections[node]: {"ros__parameters": dict(values)} for node, values in full.items()}
    body = yaml.safe_dump(doc, sort_keys=False, default_flow_style=None, width=100)
    lines = "".join(f"# {line}\n" if line else "#\n" for line in header.splitlines())
    return lines + body
