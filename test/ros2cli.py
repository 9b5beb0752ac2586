"""The real ROS 2 CLI for tests: find it, give it our run-time dependencies, build the package.

Where the CLI comes from, in this order:

* ``SSMR_ROS2CLI=PREFIX``: the bundle of ``shared/tools/ros2cli`` built by
  ``bash build.sh PREFIX`` (``.ci/run`` builds it and sets this); its venv lacks some of
  our run-time dependencies (visualization_msgs, ...), which are installed into it with the
  versions of our ``requirements.lock`` and ``--no-deps`` (pip never resolves the ROS
  packages' own dependencies), once, under a lock;
* ``ros2`` on PATH: a real ROS 2 Jazzy install (``source /opt/ros/jazzy/setup.bash``); the
  tests use the system's ``ros2``, ``colcon`` and Python, and install nothing: a missing
  dependency skips them with the ``pip install`` to run;
* neither: the tests skip, saying how to get one.

Every command runs in ``bash`` after sourcing the environment and the test workspace's
``install/setup.bash``, with the test's own ``ROS_DOMAIN_ID``.
"""

from __future__ import annotations

import fcntl
import hashlib
import importlib.metadata as md
import os
import re
import shlex
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import pytest
from patience import patience

from ssmr_common.procs import stop_group

ROOT = Path(__file__).resolve().parents[1]
ENV_VAR = "SSMR_ROS2CLI"
#: What the nodes, the recorder and the bag tools import at run time (requirements.txt);
#: their dependencies follow from our venv's metadata, their versions from requirements.lock.
RUNTIME = ("ros-jazzy-rclpy", "ros-jazzy-geometry-msgs", "ros-jazzy-nav-msgs",
           "ros-jazzy-std-srvs", "ros-jazzy-rosgraph-msgs", "ros-jazzy-diagnostic-msgs",
           "ros-jazzy-std-msgs", "ros-jazzy-visualization-msgs", "numpy", "matplotlib",
           "PyYAML", "tqdm", "rosbags", "mcap", "mcap-ros2-support", "numba", "foxglove-sdk")
#: Import names to check on a system install (where ROS packages are not pip distributions).
SYSTEM_IMPORTS = {"numpy": "numpy", "yaml": "PyYAML", "rosbags": "rosbags==0.11.9",
                  "mcap": "mcap==1.6.0", "mcap_ros2": "mcap-ros2-support==0.6.0",
                  "visualization_msgs": "ros-jazzy-visualization-msgs (apt)"}


def _norm(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def _lock_pins() -> dict[str, str]:
    pins = {}
    for line in (ROOT / "requirements.lock").read_text().splitlines():
        name, sep, version = line.strip().partition("==")
        if sep and not name.startswith("#"):
            pins[_norm(name)] = version
    return pins


def runtime_closure() -> dict[str, str]:
    """Every distribution our run time needs (RUNTIME and what they require): name -> version."""
    pins = _lock_pins()
    wanted = {_norm(n) for n in RUNTIME if _norm(n) in pins}
    todo, seen = list(wanted), set()
    while todo:
        name = todo.pop()
        if name in seen:
            continue
        seen.add(name)
        try:
            reqs = md.distribution(name).requires or []
        except md.PackageNotFoundError:
            continue
        for r in reqs:
            if "extra ==" in r:
                continue
            dep = _norm(re.split(r"[\s;<>=!~\[(]", r.strip(), maxsplit=1)[0])
            if dep in pins and dep not in seen:
                todo.append(dep)
    return {n: pins[n] for n in sorted(seen) if n in pins}


@dataclass
class Cli:
    """A ROS 2 CLI: the shell lines that set it up, and where it came from."""

    setup: str  # bash lines: the CLI's environment
    source: str  # for messages: "bundle PREFIX" or "system ros2 at PATH"
    python: str  # the interpreter the installed nodes run with

    def bash(self, ws: Path | None, command: str) -> list[str]:
        lines = ["set -e", self.setup]
        if ws is not None:
            lines.append(f"set +u; source {shlex.quote(str(ws / 'install' / 'setup.bash'))}")
        lines.append(command)
        return ["bash", "-c", "\n".join(lines)]


def _install_missing(prefix: Path) -> None:
    """Our run-time distributions the bundle's venv lacks, at our versions, without deps."""
    py = prefix / "venv" / "bin" / "python"
    need = runtime_closure()
    stamp = prefix / f".ssmr_deps_{hashlib.sha256(repr(need).encode()).hexdigest()[:16]}"
    if stamp.exists():
        return
    with open(prefix / ".ssmr_deps.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # two test runs side by side install once
        if stamp.exists():
            return
        code = ("import importlib.metadata as m, json, sys\n"
                "have = {}\n"
                "for n in json.loads(sys.argv[1]):\n"
                "    try: have[n] = m.version(n)\n"
                "    except m.PackageNotFoundError: pass\n"
                "print(json.dumps(have))")
        import json

        have = json.loads(subprocess.run([str(py), "-c", code, json.dumps(list(need))],
                                         capture_output=True, text=True, check=True).stdout)
        missing = [f"{n}=={v}" for n, v in need.items() if n not in have]
        if missing:
            r = subprocess.run([str(py), "-m", "pip", "install", "--quiet", "--no-deps",
                                *missing], capture_output=True, text=True, timeout=900)
            if r.returncode != 0:
                pytest.fail(f"cannot install {missing} into {py}: {r.stderr[-2000:]}")
        stamp.write_text("\n".join(missing) + "\n")


def find_cli() -> Cli:
    """The CLI to test with, or a pytest skip that says why there is none."""
    prefix = os.environ.get(ENV_VAR)
    if prefix:
        p = Path(prefix)
        if not (p / "env.sh").is_file():
            pytest.fail(f"{ENV_VAR}={prefix}: no env.sh there (bash build.sh {prefix} first)")
        _install_missing(p)
        return Cli(f"source {shlex.quote(str(p / 'env.sh'))}", f"bundle {p}",
                   str(p / "venv" / "bin" / "python"))
    ros2 = shutil.which("ros2")
    if ros2:
        if os.environ.get("ROS_DISTRO", "") not in ("", "jazzy"):
            pytest.skip(f"ros2 on PATH is ROS {os.environ['ROS_DISTRO']}, these tests are for"
                        " Jazzy")
        python = shutil.which("python3") or sys.executable
        missing = []
        for mod, dist in SYSTEM_IMPORTS.items():
            if subprocess.run([python, "-c", f"import {mod}"], capture_output=True).returncode:
                missing.append(dist)
        if missing:
            pytest.skip(f"the ROS install's {python} lacks {', '.join(missing)}: pip install"
                        " them (docs/development.md, 'On your own ROS 2 Jazzy install')")
        return Cli(":", f"system ros2 at {ros2}", python)
    pytest.skip(f"no ROS 2 CLI: set {ENV_VAR}=PREFIX after `bash "
                "shared/tools/ros2cli/build.sh PREFIX` (.ci/run does both), or source a ROS 2"
                " Jazzy install so that `ros2` is on PATH")


def build_workspace(cli: Cli, ws: Path) -> None:
    """colcon build of the package (what git tracks, like a fresh clone) into ``ws``."""
    src = ws / "src" / "ssmr_stabilizer"
    files = subprocess.run(["git", "ls-files", "-z", "--cached", "--others",
                            "--exclude-standard"], cwd=ROOT, capture_output=True,
                           check=True).stdout.decode().split("\0")
    for f in filter(None, files):
        if (ROOT / f).is_file():
            (src / f).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(ROOT / f, src / f)
    r = subprocess.run(cli.bash(None, f"cd {shlex.quote(str(ws))} && colcon build"
                                " --base-paths src"),
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]


class Session:
    """Commands of one test in its own ROS domain; every process started is ended."""

    def __init__(self, cli: Cli, ws: Path, env: dict, logdir: Path) -> None:
        self.cli, self.ws, self.logdir = cli, ws, logdir
        self.env = {k: v for k, v in env.items() if k != "PYTHONPATH"}  # not our source tree
        self.env["ROS_LOG_DIR"] = str(logdir / "ros_log")
        self.env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
        self.procs: list[tuple[subprocess.Popen, Path]] = []

    def run(self, command: str, timeout: float = 60.0) -> subprocess.CompletedProcess:
        return subprocess.run(self.cli.bash(self.ws, command), env=self.env, text=True,
                              capture_output=True, timeout=patience(timeout))

    def start(self, command: str, name: str) -> subprocess.Popen:
        """``command`` in the background, its own process group, output in ``name``.log."""
        log = self.logdir / f"{name}.log"
        proc = subprocess.Popen(self.cli.bash(self.ws, "exec " + command), env=self.env,
                                stdout=open(log, "wb"), stderr=subprocess.STDOUT,  # noqa: SIM115
                                start_new_session=True)
        self.procs.append((proc, log))
        return proc

    def log(self, proc: subprocess.Popen) -> str:
        return next(log for p, log in self.procs if p is proc).read_text(errors="replace")

    def wait_for(self, cond, timeout: float, poll: float = 0.2):
        """Poll ``cond()`` until it is truthy (returned) or ``patience(timeout)`` s passed
        (its last value)."""
        end = time.monotonic() + patience(timeout)
        while True:
            value = cond()
            if value or time.monotonic() > end:
                return value
            time.sleep(poll)

    def stop(self, proc: subprocess.Popen, timeout: float = 20.0) -> int:
        """SIGINT to its group (Ctrl-C), wait; SIGKILL if it hangs. Its exit code."""
        return stop_group(proc, timeout=patience(timeout))

    def close(self) -> None:
        for proc, _ in self.procs:
            self.stop(proc)
        # The CLI may have started a daemon in this domain (we pass --no-daemon, but a verb
        # without it would): stop it, or it outlives the test.
        self.run("ros2 daemon stop", timeout=60)
