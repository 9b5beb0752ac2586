"""Random and garbled parameter files (Hypothesis; see props.py).

``ssmr_experiment --params FILE`` and the nodes (``--ros-args --params-file FILE``, in a
subprocess, few examples: a node takes a second to start) either take the file or refuse
it with exit code 2 and one line of their own on stderr, never a traceback. The nodes'
files go through rcl's parser first: a file that is no YAML at all is refused before rcl
sees it; one that rcl refuses otherwise (a list of mixed types, say) also gets rcl's own
``[ERROR] [rcl]`` line before ours.
"""

from __future__ import annotations

import contextlib
import io
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest
import yaml
from hypothesis import example, given
from hypothesis import strategies as st
from patience import patience

from ssmr_control.params import CONTROLLER_SPEC
from ssmr_sim.params import SIM_SPEC
from ssmr_study import experiment

from conftest import ROOT, release_domain, unique_domain_id
from props import examples, spec_values

NODES = ("ssmr_controller", "ssmr_sim")
SPECS = {"ssmr_controller": CONTROLLER_SPEC, "ssmr_sim": SIM_SPEC}

scalars = st.one_of(
    st.none(), st.booleans(), st.integers(), st.sampled_from([10**400, -(10**30), 2**63]),
    st.floats(), st.text(max_size=30), st.sampled_from(["8", "1e400", "nan", "[1, 2]", "yes"]))
values = st.recursive(scalars, lambda inner: st.one_of(
    st.lists(inner, max_size=4), st.dictionaries(st.text(max_size=10), inner, max_size=4)),
    max_leaves=12)


@st.composite
def documents(draw):
    """A parameter document: the nodes' sections with spec names (valid values or not),
    unknown names, odd section keys; or any YAML value at all."""
    if draw(st.integers(0, 9)) == 0:
        return draw(values)
    doc = {}
    for key in draw(st.lists(st.sampled_from([*NODES, "/**", "/ssmr_controller", "other", "1"]),
                             min_size=1, max_size=3, unique=True)):
        spec = SPECS.get(key.strip("/"), CONTROLLER_SPEC)
        params = dict(draw(spec_values(spec, draw(st.lists(st.sampled_from(list(spec.params)),
                                                           max_size=4, unique=True)))))
        for name in draw(st.lists(st.sampled_from([*spec.params, "nonsense", "a.b"]),
                                  max_size=3)):
            params[name] = draw(values)
        doc[key] = {"ros__parameters": params} if draw(st.integers(0, 9)) else draw(values)
    return doc


def dumped(doc) -> bytes:
    try:
        return yaml.safe_dump(doc, allow_unicode=True).encode()
    except (yaml.YAMLError, UnicodeEncodeError):
        return yaml.safe_dump(doc).encode()


@st.composite
def garbled(draw):
    """The bytes of a document, perhaps cut, with bytes flipped or YAML syntax dropped in."""
    data = bytearray(dumped(draw(documents())))
    for _ in range(draw(st.integers(0, 3))):
        kind = draw(st.sampled_from(["cut", "flip", "insert"]))
        i = draw(st.integers(0, max(0, len(data) - 1)))
        if kind == "cut":
            del data[i:]
        elif kind == "flip" and data:
            data[i] ^= 1 << draw(st.integers(0, 7))
        else:
            data[i:i] = draw(st.sampled_from([b"{", b"[", b": ", b"'", b'"', b"&a ", b"*a",
                                              b"!!python/object ", b"\t", b"\x00", b"---\n",
                                              b"? ", b"%YAML 1.1\n", b"\xff\xfe"]))
    return bytes(data)


files = st.one_of(documents().map(dumped), garbled(), st.binary(max_size=200))

#: Known hazards, each tried first in every run.
DEEP = b"[" * 20000
BIG_INT = b"ssmr_controller:\n  ros__parameters:\n    gamma: 1" + b"0" * 400 + b"\n"
MIXED = b"ssmr_controller:\n  ros__parameters:\n    epsilon: [0.05, 'a', 0.05]\n"
NOT_YAML = b"ssmr_controller: {ros__parameters: {gamma: 8.0\n"
OUT_OF_RANGE = b"ssmr_sim:\n  ros__parameters:\n    odom_rate: 1.0e-09\n"
NOT_UTF8 = b"\x89PNG\r\n\x1a\n\x00\x00"


def one_line_of_ours(err: str, prog: str) -> str:
    """The error of ``prog``: one line, its own, at the end; before it only rcl's lines."""
    assert "Traceback" not in err, err
    lines = [x for x in err.splitlines() if x.strip()]
    assert lines and lines[-1].startswith(f"{prog}: "), err
    assert all(x.startswith("[ERROR] [") and "[rcl]" in x for x in lines[:-1]), err
    return lines[-1]


@pytest.mark.slow
@examples(100)
@given(data=files)
@example(data=DEEP)
@example(data=BIG_INT)
@example(data=NOT_YAML)
@example(data=NOT_UTF8)
@example(data=OUT_OF_RANGE)
def test_experiment_takes_a_file_or_refuses_it_in_one_line(data):
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "params.yaml"
        path.write_bytes(data)
        err, out = io.StringIO(), io.StringIO()
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
            code = experiment.main(["--params", str(path), "--duration", "0.01", "--no-plot",
                                    "--out", str(Path(tmp) / "run")])
    assert code in (0, 2)
    if code == 2:
        line = one_line_of_ours(err.getvalue(), "ssmr_experiment")
        assert len(err.getvalue().strip().splitlines()) == 1, err.getvalue()
        assert "params.yaml" in line or "parameter '" in line, line


@pytest.mark.slow
@examples(3)
@given(data=files)
@example(data=DEEP)
@example(data=BIG_INT)
def test_experiment_executable(data, tmp_path_factory):
    path = tmp_path_factory.mktemp("yaml") / "params.yaml"
    path.write_bytes(data)
    p = subprocess.run([sys.executable, "-m", "ssmr_study.experiment", "--params", str(path),
                        "--duration", "0.01", "--no-plot", "--out", str(path.parent / "run")],
                       capture_output=True, text=True, cwd=ROOT, timeout=patience(120))
    assert p.returncode in (0, 2), p.stderr
    if p.returncode == 2:
        one_line_of_ours(p.stderr, "ssmr_experiment")
        assert len(p.stderr.strip().splitlines()) == 1, p.stderr


@pytest.fixture(scope="module")
def node_env():
    domain = unique_domain_id()
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
               PYTHONPATH=str(ROOT), PYTHONUNBUFFERED="1")
    yield env
    release_domain(domain)


def run_node(module: str, prog: str, data: bytes, env: dict) -> None:
    """Start the node on the file: refused (exit 2, one line) or started (then SIGINT: 0)."""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "params.yaml"
        path.write_bytes(data)
        log = Path(tmp) / "log"
        with open(log, "wb") as out:
            proc = subprocess.Popen([sys.executable, "-m", module, "--ros-args", "--params-file",
                                     str(path)], env=env, cwd=ROOT, stdout=out,
                                    stderr=subprocess.STDOUT, start_new_session=True)
            try:
                end = time.monotonic() + 60
                started = False
                while proc.poll() is None and time.monotonic() < end:
                    if f"[{prog}]: " in log.read_text(errors="replace"):
                        started = True  # its first INFO line: parameters taken
                        break
                    time.sleep(0.05)
                if started:
                    os.killpg(proc.pid, signal.SIGINT)
                rc = proc.wait(patience(60))
            finally:
                if proc.poll() is None:
                    os.killpg(proc.pid, signal.SIGKILL)
                    proc.wait()
        text = log.read_text(errors="replace")
    assert "Traceback" not in text, text
    if started:
        assert rc == 0, text
    else:
        assert rc == 2, text
        one_line_of_ours(text, prog)


@pytest.mark.slow
@examples(3)
@given(data=files)
@example(data=NOT_YAML)  # refused before rcl sees it: one line, ours
@example(data=MIXED)  # rcl refuses it: its line, then ours
@example(data=BIG_INT)
def test_controller_takes_a_file_or_refuses_it_in_one_line(data, node_env):
    run_node("ssmr_control.controller_node", "ssmr_controller", data, node_env)


@pytest.mark.slow
@examples(2)
@given(data=files)
@example(data=OUT_OF_RANGE)
def test_simulator_takes_a_file_or_refuses_it_in_one_line(data, node_env):
    run_node("ssmr_sim.sim_node", "ssmr_sim", data, node_env)
