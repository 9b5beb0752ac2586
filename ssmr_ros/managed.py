"""Whether a node is started as a managed (lifecycle) node: read before the node exists.

A lifecycle node is another class than a plain one, so the ``managed`` parameter must be
known before rclpy creates the node. It is read from the command line as rcl would take
it: ``--params-file`` files (the sections matching the node, ``ssmr_common.yaml_params``),
then ``-p managed:=VALUE`` (a later one wins), with ``-r __node:=`` and ``-r __ns:=``
applied to the name. No ROS import here.
"""

from __future__ import annotations

import yaml

from ssmr_common.yaml_params import load_node_params

from .node_cli import params_files, split_args


def _remaps(ros: list[str]) -> dict[str, str]:
    out = {}
    for i, arg in enumerate(ros):
        if arg in ("-r", "--remap") and i + 1 < len(ros) and ":=" in ros[i + 1]:
            key, value = ros[i + 1].split(":=", 1)
            out[key.rsplit(":", 1)[-1]] = value  # "ssmr_controller:__ns" as "__ns"
    return out


def param_from_argv(argv: list[str], node: str, name: str, default):
    """The value of parameter ``name`` of ``node`` that ``argv`` gives, else ``default``."""
    _own, ros = split_args(argv)
    remap = _remaps(ros)
    node = remap.get("__node", remap.get("__name", node))
    namespace = remap.get("__ns", "/")
    value = load_node_params(params_files(ros), node, namespace).get(name, default)
    for i, arg in enumerate(ros):
        if arg in ("-p", "--param") and i + 1 < len(ros) and ":=" in ros[i + 1]:
            key, text = ros[i + 1].split(":=", 1)
            if key.split(":", 1)[-1] == name and (":" not in key or key.split(":")[0] == node):
                value = yaml.safe_load(text)  # rcl reads -p values as YAML
    return value


def managed_requested(argv: list[str], node: str) -> bool:
    """True when ``managed`` is set true for ``node`` by ``argv``."""
    return param_from_argv(argv, node, "managed", False) is True
