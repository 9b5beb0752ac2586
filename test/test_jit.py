"""ssmr_common.jit: marks cost nothing, the nodes never load numba, the paths, the cache key.

Each case that depends on what a process has imported, its environment or its cache runs in a
fresh interpreter.
"""

import json
import os
import subprocess
import sys
import textwrap

import pytest
from patience import patience

from ssmr_common import jit

from conftest import ROOT

needs_numba = pytest.mark.skipif(not jit.enabled(), reason=f"no compiled path: {jit.describe()}")


def _python(code: str, env: dict | None = None, cwd=None) -> str:
    """Run ``code`` in a fresh interpreter with the repository importable; its stdout."""
    e = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    e.update(env or {})
    r = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], env=e, cwd=cwd or ROOT,
                       capture_output=True, text=True, timeout=patience(600))
    assert r.returncode == 0, r.stdout + r.stderr
    return r.stdout


def test_jitable_returns_the_function_itself_and_registers_it():
    from ssmr_sim import friction, plant

    assert jit.REGISTRY["ssmr_sim.plant.kinematic_step"] is plant.kinematic_step
    assert jit.REGISTRY["ssmr_sim.friction.coulomb_next"] is friction.coulomb_next
    assert type(plant.kinematic_step).__name__ == "function"  # not a dispatcher

    def f(x):
        return 2.0 * x

    assert jit.jitable(f) is f and f(1.5) == 3.0


def test_the_nodes_and_the_cores_never_import_numba():
    out = _python("""
        import sys
        import ssmr_sim.sim_node, ssmr_control.controller_node, ssmr_bag.recorder
        import ssmr_sim.driver, ssmr_sim.dynamic, ssmr_sim.plant, ssmr_sim.friction
        from ssmr_sim.driver import RobotDriver
        from ssmr_sim.params import SimParams
        from ssmr_sim.driver import make_plant
        d = RobotDriver(make_plant(SimParams()), SimParams(cmd_delay=0.01))
        d.command(0.0, 0.3, 1.0)
        d.advance(0.1)
        print(sorted(m for m in sys.modules if m.split(".")[0] in ("numba", "llvmlite")))
    """)
    assert out.strip() == "[]"


def test_ssmr_numba_0_is_the_pure_python_path_with_the_same_rows():
    out = _python("""
        import json
        from ssmr_common import jit
        from ssmr_sim import batch
        from ssmr_sim.params import SimParams
        rows = batch.open_loop(SimParams(cmd_delay=0.01, odom_rate=100.0), [[0.5, 2.0]] * 30)
        print(json.dumps([jit.enabled(), jit.describe(), jit.is_compiled(batch.run_driver),
                          batch.run_driver is batch.run_driver_py, rows.tolist()]))
    """, env={"SSMR_NUMBA": "0"})
    enabled, text, compiled, same, rows = json.loads(out)
    assert (enabled, compiled, same) == (False, False, True)
    assert text == "pure Python (SSMR_NUMBA=0)"
    from ssmr_sim import batch
    from ssmr_sim.params import SimParams

    here = batch.open_loop(SimParams(cmd_delay=0.01, odom_rate=100.0), [[0.5, 2.0]] * 30)
    assert here.tolist() == rows


def test_without_numba_everything_runs_in_pure_python():
    # numba made unimportable: `import numba` raises ImportError.
    out = _python("""
        import sys
        sys.modules["numba"] = None
        import json
        from ssmr_common import jit
        from ssmr_sim import batch
        from ssmr_sim.params import SimParams
        rows = batch.open_loop(SimParams(model="dynamic"), [[0.2, 1.0]] * 20)
        print(json.dumps([jit.enabled(), jit.describe(), batch.run_driver is batch.run_driver_py,
                          float(rows[-1, 1])]))
    """)
    enabled, text, same, x = json.loads(out)
    assert not enabled and same and x > 0.0
    assert text.startswith("pure Python (numba not importable: ")


@needs_numba
def test_reachable_follows_calls_across_modules():
    from ssmr_sim import batch

    funcs, others = jit.reachable(batch.run_driver_py)
    names = {f"{f.__module__}.{f.__name__}" for f in funcs}
    assert {"ssmr_sim.batch.run_driver_py", "ssmr_sim.driver.driver_advance",
            "ssmr_sim.driver.plant_step", "ssmr_sim.dynamic.dynamic_step",
            "ssmr_sim.dynamic.contact", "ssmr_sim.plant.kinematic_step_at",
            "ssmr_sim.plant._cs", "ssmr_sim.friction.coulomb_next",
            "ssmr_sim.friction.moreau_step", "ssmr_sim.friction.tanh_step"} <= names
    assert others["ssmr_sim.driver._EPS"] == 1e-9


PKG = {
    "__init__.py": "",
    "inner.py": """
        from ssmr_common.jit import jitable
        GAIN = 2.0

        @jitable
        def scale(x):
            return GAIN * x
    """,
    "outer.py": """
        from ssmr_common.jit import compile_fast, jitable
        from .inner import scale

        @jitable
        def twice(x):
            return scale(x) + scale(x)

        def total(n):
            s = 0.0
            for k in range(n):
                s += twice(k)
            return s

        fast = compile_fast(total)
    """,
    "unrelated.py": "X = 1\n",
}

RUN = """
    import json
    from ssmr_common import jit
    from pkg import outer
    r = outer.fast(10)
    print(json.dumps([r, str(jit.cache_dir(outer.total)), jit.cache_key(outer.total),
                      sum(outer.fast.stats.cache_hits.values()),
                      sum(outer.fast.stats.cache_misses.values())]))
"""


def _write_pkg(root, changes=None):
    files = dict(PKG, **(changes or {}))
    (root / "pkg").mkdir(exist_ok=True)
    for name, text in files.items():
        (root / "pkg" / name).write_text(textwrap.dedent(text))


@pytest.mark.slow
@needs_numba
def test_the_cache_is_used_and_keyed_on_the_source_of_every_reachable_module(tmp_path):
    _write_pkg(tmp_path)
    env = {"SSMR_NUMBA_CACHE_DIR": str(tmp_path / "cache"),
           "PYTHONPATH": f"{tmp_path}{os.pathsep}{ROOT}"}

    def run():
        r, where, key, hits, misses = json.loads(_python(RUN, env, cwd=tmp_path))
        return r, where, key, hits, misses

    r1, dir1, key1, hits, misses = run()  # cold: compiled, written
    assert r1 == 4.0 * 45 and (hits, misses) == (0, 1)
    assert dir1 == str(tmp_path / "cache" / f"ssmr-{key1}")
    assert any(p.suffix == ".nbi" for p in (tmp_path / "cache").rglob("*"))
    r2, dir2, key2, hits, misses = run()  # warm: loaded
    assert (r2, key2, hits, misses) == (r1, key1, 1, 0)
    # A file no compiled function reaches: same key.
    _write_pkg(tmp_path, {"unrelated.py": "X = 2\n"})
    assert run()[2] == key1
    # The callee's module changes (numba itself would only look at outer.py): a new key,
    # compiled afresh, and the new value, not a stale one from the cache.
    _write_pkg(tmp_path, {"inner.py": PKG["inner.py"].replace("GAIN = 2.0", "GAIN = 3.0")})
    r3, dir3, key3, hits, misses = run()
    assert key3 != key1 and dir3 != dir1 and (hits, misses) == (0, 1)
    assert r3 == 6.0 * 45
    # An edit of a jitable function's own source: another key.
    _write_pkg(tmp_path, {"outer.py": PKG["outer.py"].replace("scale(x) + scale(x)",
                                                              "scale(x) + scale(x) + 1.0")})
    r4, _, key4, _, _ = run()
    assert key4 not in (key1, key3) and r4 == 4.0 * 45 + 10


def test_the_cache_root_follows_the_environment(tmp_path, monkeypatch):
    monkeypatch.delenv("SSMR_NUMBA_CACHE_DIR", raising=False)
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert jit.cache_root() == tmp_path / "xdg" / "ssmr_stabilizer" / "numba"
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "nb"))
    assert jit.cache_root() == tmp_path / "nb"
    monkeypatch.setenv("SSMR_NUMBA_CACHE_DIR", str(tmp_path / "ours"))
    assert jit.cache_root() == tmp_path / "ours"
    (tmp_path / "file").write_text("")
    monkeypatch.setenv("SSMR_NUMBA_CACHE_DIR", str(tmp_path / "file" / "sub"))
    assert jit.cache_root() is None  # not writable: compiled without a cache


def test_old_key_directories_are_pruned(tmp_path):
    import time

    for k in range(12):
        d = tmp_path / f"ssmr-{k:016x}"
        d.mkdir()
        os.utime(d, (time.time() - 1000 + k, time.time() - 1000 + k))
    (tmp_path / "other").mkdir()  # not ours: left alone
    keep = tmp_path / "ssmr-current"
    keep.mkdir()
    jit._prune(tmp_path, keep)
    left = sorted(p.name for p in tmp_path.iterdir())
    assert left == sorted(["other", "ssmr-current"] + [f"ssmr-{k:016x}" for k in range(5, 12)])


@pytest.mark.slow
@needs_numba
def test_a_function_without_a_source_file_compiles_without_a_cache():
    out = _python("""
        from ssmr_common import jit
        from ssmr_sim.plant import _cs

        def f(x):
            return _cs(x)[0]

        g = jit.compile_fast(f)
        print(jit.is_compiled(g), g(0.3) == f(0.3))
    """)
    assert out.split() == ["True", "True"]


@needs_numba
def test_direct_skips_the_typing_only_for_argument_kinds_seen_before():
    from typing import NamedTuple

    import numba
    import numpy as np

    class P(NamedTuple):
        a: float
        k: int

    d = jit.Direct(numba.njit(lambda p, x: p.a * x[0] + p.k))
    x = np.array([3.0])
    assert d(P(2.0, 1), x) == 7.0 and len(d._entries) == 1  # typed once, by the dispatcher
    entry = next(iter(d._entries.values()))
    assert entry is not d.fn and type(entry).__name__ == "builtin_function_or_method"
    assert d(P(0.5, 2), x) == 3.5 and len(d._entries) == 1  # same kinds: the wrapper
    # Another kind of field or array: typed (and compiled) anew, not cast into the first.
    assert d(P(2, 1), x) == 7.0 and len(d._entries) == 2
    assert d(P(2.0, 1), x.astype(np.float32)) == 7.0 and len(d._entries) == 3
    assert d(P(2.0, 1), x[::-1]) == 7.0  # a view with the same flags: the same entry
    assert len(d.fn.signatures) == 3
    assert jit.direct(d.fn.py_func) is d.fn.py_func  # not compiled: the function itself
