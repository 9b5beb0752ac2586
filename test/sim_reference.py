"""Reference runs of the simulator side, recorded from the implementation before numba.

Every case drives the public API (``make_plant``, ``KinematicPlant.step``,
``DynamicPlant.step``/``step_torque``, ``RobotDriver.odometry``/``command``/``advance``) with a
fixed input sequence and returns one float64 row per period. ``test/data/sim_reference.npz``
holds the inputs (commands taken from closed-loop runs of the controller, rounded to float32
so that they are plain data) and, per case, the SHA-256 of the rows' bytes and every 50th row
as recorded by the code of commit b89eae1 (plain Python, before the cores became jitable
functions). ``test_sim_reference.py`` recomputes them with the current code, through the
classes and through the jitted harness, and compares bit for bit.

    .venv/bin/python test/sim_reference.py --write   # regenerate (only on purpose)
"""

from __future__ import annotations

import hashlib
import random
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from ssmr_sim.driver import RobotDriver, make_plant  # noqa: E402
from ssmr_sim.dynamic import DynamicPlant  # noqa: E402
from ssmr_sim.params import SimParams  # noqa: E402
from ssmr_sim.plant import KinematicPlant  # noqa: E402

DATA = ROOT / "test" / "data" / "sim_reference.npz"
EVERY = 50  # rows kept in the fixture besides the hash (for a readable failure)

PAPER = dict(initial_pose=(0.0, 1.0, 0.0))
MINITRACKER = dict(
    initial_pose=(0.0, 1.0, 0.0), model="dynamic", odom_rate=50.0,
    odom_noise_position=0.001, odom_noise_heading=0.002, odom_noise_linear=0.005,
    odom_noise_angular=0.02, cmd_delay=0.02, linear_max_velocity=0.4, angular_max_velocity=4.0,
)

#: name -> (SimParams fields, commands key in the npz). Commands: one (v_x, omega) per
#: odometry period, sent at t = k T, as closed_loop.run does.
DRIVER_CASES = {
    "exact_gamma8": (dict(PAPER), "cmd_gamma8"),
    "exact_gamma40": (dict(PAPER), "cmd_gamma40"),
    "moreau_gamma40": (dict(PAPER, coulomb_step="moreau"), "cmd_gamma40"),
    "tanh_gamma40": (dict(PAPER, friction="tanh"), "cmd_gamma40"),
    "tanh_soft_gamma40": (dict(PAPER, friction="tanh", tanh_slope=50.0), "cmd_gamma40"),
    "dynamic_gamma8": (dict(PAPER, model="dynamic"), "cmd_gamma8"),
    "minitracker": (dict(MINITRACKER), "cmd_minitracker"),
    "minitracker_seed7": (dict(MINITRACKER, seed=7), "cmd_minitracker"),
    # Every condition at once, on the kinematic plant: encoders, both delays (not multiples
    # of the plant step), acceleration limits, noise.
    "kinematic_all_conditions": (dict(
        MINITRACKER, model="kinematic", odometry_source="encoders", odom_delay=0.0133,
        cmd_delay=0.0071, linear_max_acceleration=2.0, angular_max_acceleration=20.0,
        seed=3), "cmd_minitracker"),
    "dynamic_encoders_delay": (dict(
        MINITRACKER, odometry_source="encoders", odom_delay=0.03, step_rate=1000.0,
        linear_max_acceleration=1.5, odom_rate=100.0, seed=11), "cmd_minitracker"),
    "moreau_all_conditions_100hz": (dict(
        MINITRACKER, model="kinematic", coulomb_step="moreau", odom_rate=100.0,
        step_rate=1000.0, cmd_delay=0.013, odom_delay=0.004, seed=5), "cmd_minitracker"),
}

#: Direct stepping of a plant (no driver), as closed_loop.run does with all conditions off,
#: and with uneven steps: name -> (plant factory, number of steps, seed).
DIRECT_CASES = ("kinematic_exact_uneven", "kinematic_moreau_uneven", "kinematic_tanh_uneven",
                "dynamic_uneven", "dynamic_torque", "exact_gamma40_direct",
                "dynamic_gamma8_direct")


def _driver_rows(fields: dict, cmds: np.ndarray) -> np.ndarray:
    """t, ground truth (6), the odometry message (7), applied (2), step twist (2) per period."""
    sim = SimParams(**fields)
    drv = RobotDriver(make_plant(sim), sim)
    T = drv.odom_period
    rows = []
    n = len(cmds)
    for k in range(n + 1):
        t = k * T
        m = drv.odometry(t)
        st = drv.state
        rows.append((t, st.X, st.Y, st.theta, st.v_x, st.v_y, st.omega, *m, *drv.applied,
                     *drv.plant.step_twist))
        if k == n:
            break
        drv.command(t, float(cmds[k, 0]), float(cmds[k, 1]))
        drv.advance((k + 1) * T)
    return np.array(rows, dtype=float)


def _state_row(p) -> tuple:
    st = p.state
    row = (st.X, st.Y, st.theta, st.v_x, st.v_y, st.omega, *p.step_twist)
    if isinstance(p, DynamicPlant):
        row += (p.tau_left, p.tau_right, p.work_in, p.work_friction)
    return row


def direct_inputs(name: str, cmds: dict[str, np.ndarray]) -> tuple[dict, np.ndarray]:
    """(plant keyword arguments, (n, 3) inputs) of a direct case: (v_x, omega, dt) per step,
    or (tau_left, tau_right, h) for ``dynamic_torque``."""
    rng = random.Random(name)
    if name.endswith("_direct"):  # closed_loop.run's direct path: sub steps per period
        key = "cmd_gamma40" if "gamma40" in name else "cmd_gamma8"
        kind = dict(model="dynamic" if name.startswith("dynamic") else "kinematic")
        dt = 1.0 / SimParams().step_rate
        return kind, np.column_stack([cmds[key], np.full(len(cmds[key]), dt)])
    if name == "dynamic_torque":
        rows = []
        for _ in range(3000):
            tl, tr = rng.uniform(-0.15, 0.15), rng.uniform(-0.15, 0.15)
            rows.append((tl, tr, rng.choice((1e-4, 5e-4, 2e-3))))
        return dict(model="dynamic", initial_pose=(0.5, -0.25, 1.0)), np.array(rows)
    if name == "dynamic_uneven":
        kind = dict(model="dynamic", max_step=7e-4)
    else:
        kind = dict(model="kinematic", friction="tanh" if "tanh" in name else "coulomb",
                    coulomb_step="moreau" if "moreau" in name else "exact", tanh_slope=1e4)
    kind["initial_pose"] = (0.0, 1.0, -0.3)
    rows = []
    v, w = 0.0, 0.0
    for i in range(1000 if kind["model"] == "dynamic" else 3000):
        if i % 7 == 0:  # piecewise-constant inputs, sometimes reversing, sometimes zero
            v = rng.choice((0.0, rng.uniform(-3.0, 3.0)))
            w = rng.choice((0.0, rng.uniform(-9.0, 9.0), -w))
        rows.append((v, w, rng.choice((5e-4, 1e-3, 0.0123, 0.05, 0.2))))
    return kind, np.array(rows)


def direct_plant(kind: dict):
    """The plant of a direct case, at its start pose."""
    kw = dict(kind)
    pose = kw.pop("initial_pose", (0.0, 1.0, 0.0))
    if kw.pop("model") == "dynamic":
        p = DynamicPlant(**kw)
    else:
        p = KinematicPlant(**kw)
    p.reset(*pose)
    return p


def _direct_rows(name: str, cmds: dict[str, np.ndarray]) -> np.ndarray:
    kind, inputs = direct_inputs(name, cmds)
    p = direct_plant(kind)
    step = p.step_torque if name == "dynamic_torque" else p.step
    rows = []
    for a, b, h in inputs.tolist():
        step(a, b, h)
        rows.append(_state_row(p))
    return np.array(rows, dtype=float)


def digest(rows: np.ndarray) -> str:
    return hashlib.sha256(np.ascontiguousarray(rows, dtype="<f8").tobytes()).hexdigest()


def commands_from_closed_loops() -> dict[str, np.ndarray]:
    """The inputs: commands of closed-loop runs (the controller of the time), float32-rounded."""
    from ssmr_study.experiment import load_params, simulate

    out = {}
    for key, cfg, dur in (("cmd_gamma8", "paper_gamma8.yaml", 1.5),
                          ("cmd_gamma40", "paper_gamma40.yaml", 1.0),
                          ("cmd_minitracker", "minitracker.yaml", 20.0)):
        c, s = load_params([str(ROOT / "config" / cfg)])
        r = simulate(c, s, dur, None)
        cmd = np.column_stack([r.column("cmd_v_x"), r.column("cmd_omega")])[:-1]
        out[key] = cmd.astype(np.float32).astype(np.float64)
    return out


def compute(cmds: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Rows of every case with the current code (plain Python classes)."""
    out = {name: _driver_rows(fields, cmds[key]) for name, (fields, key) in DRIVER_CASES.items()}
    out |= {name: _direct_rows(name, cmds) for name in DIRECT_CASES}
    return out


def load() -> tuple[dict[str, np.ndarray], dict[str, str], dict[str, np.ndarray]]:
    """(commands, digests, every 50th row) from the fixture."""
    z = np.load(DATA)
    cmds = {k: z[k] for k in z.files if k.startswith("cmd_")}
    digests = {k[len("sha_"):]: str(z[k]) for k in z.files if k.startswith("sha_")}
    sampled = {k[len("rows_"):]: z[k] for k in z.files if k.startswith("rows_")}
    return cmds, digests, sampled


def assert_same(name: str, rows: np.ndarray, sampled: dict[str, np.ndarray],
                digests: dict[str, str]) -> None:
    """``rows`` of case ``name`` are the recorded ones, bit for bit: the kept rows compared as
    integers (so that -0.0 != 0.0 and NaN == NaN: the failure says where a difference starts),
    then the hash of all of them."""
    kept = rows[::EVERY]
    assert kept.shape == sampled[name].shape, name
    bad = np.nonzero(np.any(kept.view(np.int64) != sampled[name].view(np.int64), axis=1))[0]
    assert bad.size == 0, (f"{name}: first differing kept row {bad[0] * EVERY}:\n"
                           f"now  {kept[bad[0]].tolist()}\nthen {sampled[name][bad[0]].tolist()}")
    assert digest(rows) == digests[name], name


def main() -> int:
    if "--write" not in sys.argv:
        print(__doc__)
        return 2
    cmds = commands_from_closed_loops()
    rows = compute(cmds)
    arrays = dict(cmds)
    for name, r in rows.items():
        assert np.all(np.isfinite(r)), name
        arrays[f"sha_{name}"] = np.array(digest(r))
        arrays[f"rows_{name}"] = r[::EVERY]
        print(f"{name:30} {r.shape}  {digest(r)[:16]}")
    DATA.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(DATA, **arrays)
    print(f"wrote {DATA} ({DATA.stat().st_size / 1024:.0f} KiB)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
