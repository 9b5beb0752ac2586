"""The command line of a node executable before ROS starts: ``--help``, and start-up errors.

``ros2 run ssmr_stabilizer ssmr_sim --help`` prints the usage and the parameters (from the
spec) and exits 0; an argument that is neither ``--help`` nor inside ``--ros-args`` is
refused, and a ``--params-file`` that does not exist gives one line and exit code 2, as a
parameter out of range does. No ROS import here (``ssmr_ros.shutdown.init_ros`` calls this).
"""

from __future__ import annotations

import sys
from pathlib import Path

from ssmr_common.params import Spec
from ssmr_common.yaml_params import read_yaml

USAGE_EXIT = 2  # bad command line, bad parameter: as argparse and the nodes' ParameterError


class UsageError(Exception):
    """A bad command line: printed as ``prog: error: ...``, exit code 2."""


def split_args(argv: list[str]) -> tuple[list[str], list[str]]:
    """(the executable's own arguments, the ROS arguments) of ``argv[1:]``.

    ROS arguments are those between ``--ros-args`` and ``--`` (or the end); there may be
    several such sections.
    """
    own: list[str] = []
    ros: list[str] = []
    inside = False
    for arg in argv[1:]:
        if arg == "--ros-args":
            inside = True
        elif inside and arg == "--":
            inside = False
        elif inside:
            ros.append(arg)
        else:
            own.append(arg)
    return own, ros


def params_files(ros: list[str]) -> list[str]:
    out = []
    for i, arg in enumerate(ros):
        if arg == "--params-file" and i + 1 < len(ros):
            out.append(ros[i + 1])
    return out


def usage(prog: str, summary: str, spec: Spec) -> str:
    """The ``--help`` text: how to start the node, then one line per parameter."""
    lines = [
        f"usage: ros2 run ssmr_stabilizer {prog} [--ros-args [--params-file FILE]"
        " [-p NAME:=VALUE] [-r __ns:=/NAMESPACE] [-r FROM:=TO] ...]",
        "",
        summary.replace("``", "").strip(),
        "",
        "options:",
        "  -h, --help   print this help and exit",
        "  --ros-args   the standard ROS 2 arguments: --params-file FILE (keys /**/" + prog
        + ": in any namespace), -p NAME:=VALUE, -r __ns:=/robot1, -r odom:=/other/odom,"
        " --log-level debug",
        "",
        f"parameters (`ros2 param describe /{prog} NAME` while it runs):",
    ]
    for p in spec:
        ro = ", read-only" if p.read_only else ""
        default = list(p.default) if p.kind == "float_list" else p.default
        lines.append(f"  {p.name} = {default!r}  ({p.range_text()}{ro})")
        lines.append(f"      {p.description}")
    return "\n".join(lines)


def check_argv(prog: str, argv: list[str], summary: str, spec: Spec) -> None:
    """``--help``: print the usage, exit 0. Raise UsageError for what ROS would choke on."""
    own, ros = split_args(argv)
    if "-h" in own or "--help" in own:
        print(usage(prog, summary, spec))
        raise SystemExit(0)
    if own:
        raise UsageError(f"unknown argument{'s' if len(own) > 1 else ''} {' '.join(own)}"
                         " (ROS arguments go after --ros-args; see --help)")
    if ros and ros[-1] == "--params-file":
        raise UsageError("--params-file needs a file name")
    for f in params_files(ros):
        path = Path(f)
        if not path.is_file():
            why = "is a directory" if path.is_dir() else "no such file"
            raise UsageError(f"--params-file {f}: {why}")
        try:  # a file that is no YAML at all: one line here, not rcl's error and a traceback
            read_yaml(path)
        except ValueError as exc:
            raise UsageError(str(exc)) from None


def fail(prog: str, text: str) -> None:
    """One line on stderr, exit code 2."""
    print(f"{prog}: error: {text}", file=sys.stderr)
    raise SystemExit(USAGE_EXIT)
