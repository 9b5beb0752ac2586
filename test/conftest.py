"""Test set-up: the repository root on sys.path; DDS on loopback; a ROS domain per test.

Markers (setup.cfg): ``ros`` (starts DDS participants: nodes, in this process or as
processes), ``dask`` (starts a Dask cluster), ``cli`` (the real ``ros2`` command), ``slow``
(takes more than a few seconds alone). ``make test-core`` runs the rest, the pure-code
tests. A test that uses the ``ros_env`` fixture is marked ``ros`` here, whatever its file
says; every other one says so itself (``pytestmark`` or a decorator).
"""

import os
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")

_DOMAIN_DIR = Path(os.environ.get("SSMR_DOMAIN_LOCKS", "/tmp/ssmr_ros_domains"))
_held: dict = {}  # domain -> its lock file, held by this process


def unique_domain_id() -> int:
    """A ROS_DOMAIN_ID that no other process on this machine holds: tests 1-99.

    Every id is a lock file (``flock``), held until :func:`release_domain` or the end of
    the process, so two pytest runs side by side (two checkouts, CI beside a developer)
    never share a domain and never see each other's nodes. Benchmarks use 100-232.
    """
    import fcntl

    _DOMAIN_DIR.mkdir(parents=True, exist_ok=True)
    start = os.getpid() * 7
    for k in range(99):
        domain = 1 + (start + k) % 99
        f = open(_DOMAIN_DIR / f"{domain}.lock", "w")  # noqa: SIM115
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            f.close()
            continue
        _held[domain] = f
        return domain
    raise RuntimeError(f"all ROS domains 1-99 are held by other processes ({_DOMAIN_DIR})")


def release_domain(domain: int) -> None:
    """Give ``domain`` back (its test has ended every process it started)."""
    f = _held.pop(domain, None)
    if f is not None:
        f.close()


@pytest.fixture
def ros_env(monkeypatch):
    """Environment for ROS processes of one test: its own domain, loopback discovery.

    Also set in this process (rclpy reads it at init), and returned as a dict for
    subprocess.Popen(env=...).
    """
    domain = unique_domain_id()
    monkeypatch.setenv("ROS_DOMAIN_ID", str(domain))
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    env["PYTHONUNBUFFERED"] = "1"
    yield env
    release_domain(domain)


def pytest_collection_modifyitems(config, items):
    for item in items:
        if "ros_env" in item.fixturenames:
            item.add_marker(pytest.mark.ros)
        if "cli" in item.fixturenames:
            item.add_marker(pytest.mark.cli)


# -- the real ros2 CLI (test/ros2cli.py), shared by the files that drive the package with it ---
@pytest.fixture(scope="session")
def cli():
    """The real ``ros2`` (``SSMR_ROS2CLI``, else a ``ros2`` on PATH; else the test skips)."""
    from ros2cli import find_cli

    return find_cli()


@pytest.fixture(scope="session")
def ws(cli, tmp_path_factory):
    """A colcon workspace with this package built and installed: once per worker."""
    from ros2cli import build_workspace

    ws = tmp_path_factory.mktemp("ros2cli_ws")
    build_workspace(cli, ws)
    return ws


@pytest.fixture
def ros2(cli, ws, ros_env, tmp_path):
    """A shell session of one test: the workspace sourced, the test's own ROS domain."""
    from ros2cli import Session

    s = Session(cli, ws, ros_env, tmp_path)
    yield s
    s.close()
