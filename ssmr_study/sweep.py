"""Sweeps of the offline closed loop: a grid of parameter values, run as tasks on Dask.

A :class:`Plan` is the grid (the product of its :class:`Axis` values) over a base parameter
set (the files and ``--set``). Every point is checked against the nodes' specs before
anything runs. :func:`run_batch` is the one task function: it runs a batch of points and
returns their rows (plain values: the swept parameters, every metric, ``converged``,
``error``). :class:`Cluster` holds the Dask client, on an embedded LocalCluster or on a
scheduler; the client gathers every result itself, so a task whose worker dies is run again
elsewhere by the scheduler and nothing is lost. :func:`run_sweep` writes the rows to
``DIR/results.parquet`` as they come (:mod:`ssmr_study.results`) and skips the points the
table already holds, which is how an interrupted sweep resumes.

Dask, pyarrow and tqdm are imported only when a sweep runs: a single run, and the nodes,
start as fast as without them.
"""

from __future__ import annotations

import itertools
import json
import logging
import os
import uuid
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import ExitStack
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from ssmr_common.params import ParameterError

from .metrics import converged
from .results import TableWriter, read_table
from .runparams import SPECS, BaseParams, Key, parse_key, plain

#: ``run_one(ctrl, sim, duration, control_rate, out, plot) -> metrics``: one run (and its
#: per-run outputs in ``out`` if not None), e.g. :func:`ssmr_study.experiment.run_point`.
RunOne = Callable[..., Mapping[str, Any]]

#: A batch never holds more runs than this. The Dask overhead is several ms of CPU per task
#: on this 2-core machine (scheduler, worker and client together; bench/bench_sweep.py): 128
#: runs of 3-5 ms each (10 s paper runs) keep it near 1 %.
MAX_BATCH = 128
#: The auto batch sizes fall as the sweep nears its end (a "guided" schedule): each task takes
#: the runs left over ``TAIL_SPLIT`` times the workers, at most :data:`MAX_BATCH`. Large
#: tasks while much is left (few tasks, little overhead), small ones at the end, so a worker
#: slowed by another program does not leave the others idle behind its last task
#: (bench/README.md). 2, not 4: half the tasks (1000 runs on 2 workers: 15, not 29), each
#: costing the client's process several ms of the same two cores.
TAIL_SPLIT = 2
#: The fixed auto size (:func:`auto_batch`, the tuner's) leaves this many tasks per worker at
#: least; the guided sizes fall no lower than it, nor than :data:`MIN_BATCH` (a task of one
#: 10 s paper run is two thirds overhead; one of 16 is about 55 ms of work, the most that
#: the last task can leave a worker idle).
TASKS_PER_WORKER = 16
MIN_BATCH = 16
#: Columns that close every row, after the swept parameters and the metrics.
TAIL = ("converged", "error")


class SweepError(ValueError):
    """A user error in a sweep (a bad value, a foreign table): one line, exit code 2."""


def fmt_value(v: Any) -> str:
    return json.dumps(plain(v))


@dataclass(frozen=True)
class Axis:
    """One swept parameter and its values, each checked and converted by the node's spec."""

    key: Key
    values: tuple[Any, ...]

    @property
    def name(self) -> str:
        return str(self.key)


def make_axis(key: Key | str, values: Sequence[Any], option: str = "--sweep") -> Axis:
    k = key if isinstance(key, Key) else parse_key(key)
    if not values:
        raise SweepError(f"{option} {k}: no values")
    checked: list[Any] = []
    for v in values:
        try:
            c = k.check(v)
        except ParameterError as exc:
            raise SweepError(f"{option} {k}: value {fmt_value(v)}: {exc}") from None
        if c in checked:
            raise SweepError(f"{option} {k}: value {fmt_value(c)} given twice")
        checked.append(c)
    return Axis(k, tuple(checked))


def parse_axis(text: str) -> Axis:
    """``NODE.NAME=V1,V2,...``: the right-hand side is read as a YAML flow sequence (it is
    wrapped in ``[...]``), so values may be numbers, strings or lists:
    ``ssmr_sim.initial_pose=[0,1,0],[1,0,0]``. ``NAME`` alone is the controller's."""
    name, sep, rhs = text.partition("=")
    if not sep or not rhs.strip():
        raise SweepError(f"--sweep expects NODE.NAME=V1,V2,... (got {text!r})")
    try:
        key = parse_key(name)
    except ParameterError as exc:
        raise SweepError(f"--sweep: {exc}") from None
    try:
        values = yaml.safe_load("[" + rhs + "]")
    except yaml.YAMLError as exc:
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise SweepError(f"--sweep {key}: cannot read {rhs!r} as V1,V2,...: {problem}") from None
    return make_axis(key, values)


def seeds_axis(n: int) -> Axis:
    """``ssmr_sim.seed`` = 0 .. n-1 (``--seeds N``)."""
    if n < 1:
        raise SweepError(f"--seeds: expected a count >= 1 (got {n})")
    return make_axis("ssmr_sim.seed", list(range(n)), "--seeds")


def read_starts(path: Path) -> list[Any]:
    """Start poses from a YAML file: a list of [X, Y, theta], or a mapping with ``starts:``."""
    try:
        doc = yaml.safe_load(Path(path).read_text())
    except OSError as exc:
        raise SweepError(f"--starts: cannot read {path}: {exc.strerror}") from None
    except yaml.YAMLError as exc:
        raise SweepError(f"--starts: {path} is not valid YAML: {exc}") from None
    if isinstance(doc, dict):
        doc = doc.get("starts")
    if not isinstance(doc, list):
        raise SweepError(f"--starts: {path}: expected a list of [X, Y, theta] (or starts: [...])")
    return doc


def starts_axis(path: Path) -> Axis:
    """``ssmr_sim.initial_pose`` over the poses of a file (``--starts FILE``)."""
    return make_axis("ssmr_sim.initial_pose", read_starts(path), "--starts")


def run_dir_name(point: Mapping[str, Any]) -> str:
    """``gamma_8``, ``gamma_8_seed_0``: the per-run output directory of a point."""
    parts = []
    for name, v in point.items():
        k = parse_key(name)
        short = k.name + ("" if k.index is None else str(k.index))
        if isinstance(v, (list, tuple)):
            text = ",".join(_num(x) for x in v)
        else:
            text = _num(v) if isinstance(v, float) else str(v)
        parts.append(f"{short}_{text}")
    return "_".join(parts).replace("/", "-").replace(" ", "")


def _num(x: float) -> str:
    short = format(x, "g")
    return short if float(short) == x else repr(x)


@dataclass
class Plan:
    """A grid of runs: the product of ``axes`` over ``base`` with ``fixed`` overrides."""

    base: BaseParams
    axes: list[Axis]
    fixed: dict[str, Any] = field(default_factory=dict)
    duration: float = 10.0
    control_rate: float | None = None

    def __post_init__(self) -> None:
        seen: dict[tuple[str, str], Key] = {}
        for a in self.axes:
            other = seen.get((a.key.node, a.key.name))
            if other is not None and (other == a.key or None in (other.index, a.key.index)):
                raise SweepError(f"--sweep {a.key}: swept twice (with {other})")
            seen[(a.key.node, a.key.name)] = a.key

    @property
    def names(self) -> list[str]:
        return [a.name for a in self.axes]

    def size(self) -> int:
        n = 1
        for a in self.axes:
            n *= len(a.values)
        return n

    def points(self) -> list[dict[str, Any]]:
        """Every grid point, the first axis varying slowest."""
        names = self.names
        return [dict(zip(names, combo)) for combo in
                itertools.product(*(a.values for a in self.axes))]

    def key(self, point: Mapping[str, Any]) -> str:
        """The identity of a run in the table: its swept values."""
        return json.dumps([plain(point[n]) for n in sorted(self.names)])

    def check(self) -> None:
        """Build every point's parameter objects (each node's combinations on their own:
        a node's validity depends only on its own values); SweepError names the point."""
        for node in SPECS:
            axes = [a for a in self.axes if a.key.node == node]
            names = [a.name for a in axes]
            for combo in itertools.product(*(a.values for a in axes)):
                point = dict(zip(names, combo))
                try:
                    self.base.build_node(node, {**self.fixed, **point})
                except ParameterError as exc:
                    if not point:
                        raise SweepError(str(exc)) from None
                    where = ", ".join(f"{k}={fmt_value(v)}" for k, v in point.items())
                    raise SweepError(f"sweep point {where}: {exc}") from None

    def identity(self) -> dict[str, Any]:
        """What makes two sweeps the same, but for their values (``DIR/sweep.json``)."""
        ctrl, sim = self.base.merged(self.fixed)
        whole = {(a.key.node, a.key.name) for a in self.axes if a.key.index is None}
        return {
            "swept": sorted(self.names),
            "duration": self.duration,
            "control_rate": self.control_rate,
            "ssmr_controller": {k: plain(v) for k, v in sorted(ctrl.items())
                                if ("ssmr_controller", k) not in whole},
            "ssmr_sim": {k: plain(v) for k, v in sorted(sim.items())
                         if ("ssmr_sim", k) not in whole},
        }


def run_batch(run_one: RunOne, base: BaseParams, fixed: Mapping[str, Any],
              points: Sequence[Mapping[str, Any]], duration: float,
              control_rate: float | None, outs: Sequence[str | None] | None = None,
              plot: bool = False) -> list[dict[str, Any]]:
    """The task: run ``points`` one after the other; one row of plain values per point.

    A run that raises is a row with its ``error`` (and no metrics): one diverging run does
    not cost the rest of the sweep.
    """
    rows = []
    for i, point in enumerate(points):
        row: dict[str, Any] = {k: plain(v) for k, v in point.items()}
        try:
            ctrl, sim = base.build({**fixed, **point})
            m = run_one(ctrl, sim, duration, control_rate, outs[i] if outs else None, plot)
        except Exception as exc:  # recorded in the row, see the docstring
            row["converged"] = None
            row["error"] = f"{type(exc).__name__}: {exc}"
        else:
            row.update(m)
            row["converged"] = converged(m, ctrl.epsilon[0])
            row["error"] = None
        rows.append(row)
    return rows


def auto_batch(n_runs: int, n_workers: int) -> int:
    """One batch size for ``n_runs``: at least :data:`TASKS_PER_WORKER` tasks per worker."""
    return max(1, min(MAX_BATCH, n_runs // (TASKS_PER_WORKER * max(1, n_workers))))


def batch_sizes(n_runs: int, n_workers: int, batch: int | None = None) -> list[int]:
    """The sizes of the tasks of ``n_runs`` runs, in the order they are submitted (and run):
    ``batch`` each if given, else the guided schedule of :data:`TAIL_SPLIT`."""
    if batch:
        return [min(batch, n_runs - i) for i in range(0, n_runs, batch)]
    sizes, left, split = [], n_runs, TAIL_SPLIT * max(1, n_workers)
    least = min(MIN_BATCH, auto_batch(n_runs, n_workers))
    while left > 0:
        b = min(MAX_BATCH, left, max(least, -(-left // split)))
        sizes.append(b)
        left -= b
    return sizes


def default_workers() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def _call_packed(blob: bytes) -> bytes:
    """The task as Dask runs it: ``fn(*args)`` from one pickle, its result as one pickle.

    Dask walks a task's arguments (looking for futures in nested lists and dicts) and sizes
    its result (the same walk over a list of row dicts); bytes are neither walked nor
    sized, and travel as one frame."""
    import cloudpickle

    fn, args = cloudpickle.loads(blob)
    return cloudpickle.dumps(fn(*args), protocol=5)


class Cluster:
    """A Dask client and, unless ``scheduler`` is given, the LocalCluster it runs on.

    Embedded: ``workers`` worker processes (default one per core) of one thread each, the
    closed loop being single-threaded Python. ``scheduler``: the address of a running
    ``dask scheduler`` (``tcp://HOST:PORT``) whose ``dask worker`` s have this package
    installed. Use as a context manager; :meth:`map_unordered` runs the tasks.
    """

    def __init__(self, workers: int | None = None, scheduler: str | None = None,
                 timeout: float = 30.0) -> None:
        if workers is not None and workers < 1:
            raise SweepError(f"--workers: expected >= 1 (got {workers})")
        self.workers = workers
        self.scheduler = scheduler
        self.timeout = timeout
        self.client: Any = None
        self.cluster: Any = None

    def __enter__(self) -> Cluster:
        from distributed import Client, LocalCluster

        if self.scheduler:
            try:
                self.client = Client(self.scheduler, timeout=self.timeout)
            except (OSError, TimeoutError, ValueError) as exc:
                raise SweepError(f"cannot reach the Dask scheduler at {self.scheduler}: "
                                 f"{exc}") from None
        else:
            import dask

            from .dask_setup import SWEEP_CONFIG

            # Logs at CRITICAL only: its shutdown talk (heartbeats to a scheduler that closed
            # first, ...) is noise to a sweep; run_sweep reports the tasks that failed.
            # Dask polls less (SWEEP_CONFIG says what and why).
            with dask.config.set(SWEEP_CONFIG):
                self.cluster = LocalCluster(
                    n_workers=self.workers or default_workers(), threads_per_worker=1,
                    processes=True, dashboard_address=":0", silence_logs=logging.CRITICAL,
                    preload=["ssmr_study.dask_setup"])
            self.client = Client(self.cluster)
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        if self.client is not None:
            self.client.close()
            self.client = None
        if self.cluster is not None:
            self.cluster.close()
            self.cluster = None

    @property
    def address(self) -> str:
        return self.client.scheduler.address

    @property
    def n_workers(self) -> int:
        return len(self.client.scheduler_info().get("workers", {}))

    def map_unordered(self, fn: Callable[..., Any], arglist: Sequence[tuple]
                      ) -> Iterator[tuple[int, Any, BaseException | None]]:
        """Submit ``fn(*args)`` for each args; yield ``(index, result, None)`` or
        ``(index, None, exception)`` as each task finishes. Leaving early (an exception, a
        Ctrl-C, ``close()`` of the generator) cancels the tasks not yet done."""
        import pickle

        import cloudpickle
        from distributed import as_completed

        name = getattr(fn, "__name__", "task")
        futures = [self.client.submit(_call_packed, cloudpickle.dumps((fn, args), protocol=5),
                                      key=f"{name}-{uuid.uuid4().hex}")
                   for args in arglist]
        index = {f.key: i for i, f in enumerate(futures)}
        pending = set(index)
        try:
            for fut in as_completed(futures):
                i = index[fut.key]
                pending.discard(fut.key)
                try:
                    result = pickle.loads(fut.result())
                except Exception as exc:  # handed to the caller
                    yield i, None, exc
                else:
                    yield i, result, None
                fut.release()
        finally:
            left = [f for f in futures if f.key in pending]
            if left and self.client is not None:
                self.client.cancel(left)


class InProcess:
    """:class:`Cluster`'s interface, the tasks run here one after another (``--workers 0``:
    no Dask; the serial baseline of bench/bench_sweep.py)."""

    n_workers = 1

    def __enter__(self) -> InProcess:
        return self

    def __exit__(self, *exc: object) -> None:
        pass

    def map_unordered(self, fn: Callable[..., Any], arglist: Sequence[tuple]
                      ) -> Iterator[tuple[int, Any, BaseException | None]]:
        for i, args in enumerate(arglist):
            try:
                result = fn(*args)
            except Exception as exc:  # handed to the caller, as Cluster does
                yield i, None, exc
            else:
                yield i, result, None


@dataclass
class Outcome:
    """What :func:`run_sweep` did."""

    path: Path
    total: int  # grid points
    already: int  # in the table before this call (resume)
    ran: int  # runs done by this call
    failed: list[str] = field(default_factory=list)  # tasks that failed (runs left to do)
    interrupted: bool = False
    rows: list[dict[str, Any]] = field(default_factory=list)


def open_table(plan: Plan, out: Path, fmt: str = "parquet", overwrite: bool = False,
               interval: float = 2.0) -> TableWriter:
    """The writer of ``out/results.FMT``, holding the rows already there if it is the same
    sweep (``out/sweep.json``); SweepError if ``out`` holds another sweep."""
    path = out / f"results.{fmt}"
    meta = out / "sweep.json"
    ident = plan.identity()
    rows: list[dict[str, Any]] = []
    if path.exists() and not overwrite:
        try:
            old = json.loads(meta.read_text())
        except (OSError, ValueError):
            raise SweepError(f"{path} exists without a readable {meta}: pass --overwrite to "
                             "start afresh, or another --out") from None
        diff = _differences(old, ident)
        if diff:
            raise SweepError(f"{out} holds another sweep (it differs in {', '.join(diff)}): "
                             "pass --overwrite to replace it, or another --out")
        try:
            rows = read_table(path)
        except Exception as exc:  # any unreadable file is a user error here
            raise SweepError(f"cannot read {path}: {exc}; pass --overwrite to start afresh"
                             ) from None
        keys = {a.name: a.key for a in plan.axes}
        for row in rows:
            for name, k in keys.items():
                try:
                    row[name] = plain(k.check(row[name]))
                except (KeyError, ParameterError):
                    raise SweepError(f"{path}: a row without a valid {name}; pass --overwrite "
                                     "to start afresh") from None
    out.mkdir(parents=True, exist_ok=True)
    tmp = meta.with_name(".sweep.json.tmp")
    tmp.write_text(json.dumps(ident, indent=1) + "\n")
    os.replace(tmp, meta)
    order = {plan.key(p): i for i, p in enumerate(plan.points())}
    n = len(order)
    writer = TableWriter(path, rows, key=plan.key, tail=TAIL,
                         order=lambda k: order.get(k, n),
                         metadata={"ssmr_sweep": json.dumps(ident)}, interval=interval)
    if not path.exists() or overwrite:
        writer.flush(force=True)  # the table exists, readable, before the first run
    return writer


def _differences(old: Mapping[str, Any], new: Mapping[str, Any]) -> list[str]:
    out = []
    for k in sorted(set(old) | set(new)):
        a, b = old.get(k), new.get(k)
        if a == b:
            continue
        if isinstance(a, dict) and isinstance(b, dict):
            out += [f"{k}.{n}" for n in sorted(set(a) | set(b)) if a.get(n) != b.get(n)]
        else:
            out.append(f"{k} ({fmt_value(a)} -> {fmt_value(b)})")
    return out


def run_sweep(plan: Plan, out: Path, run_one: RunOne, *,
              cluster: Cluster | InProcess | None = None,
              workers: int | None = None, scheduler: str | None = None,
              batch: int | None = None, fmt: str = "parquet", per_run: bool = False,
              plot: bool = False, progress: bool = True, overwrite: bool = False,
              interval: float = 2.0, log: Callable[[str], None] | None = None) -> Outcome:
    """Run every point of ``plan`` not yet in ``out/results.FMT``; the table as runs finish.

    ``cluster``: an open :class:`Cluster` to use (else one is made from ``workers`` /
    ``scheduler`` and closed at the end; ``workers=0``: in this process, no Dask).
    ``per_run``: each run also writes its trajectory CSV and metrics (and ``plot``: its
    figure) in ``out/NAME_VALUE...`` (on the worker's file system). A Ctrl-C stops the
    sweep with the table written: ``Outcome.interrupted``.
    """
    plan.check()
    table = open_table(plan, out, fmt, overwrite, interval)
    points = plan.points()
    done = {k for k, r in table.rows.items() if r.get("error") is None}
    todo = [p for p in points if plan.key(p) not in done]
    res = Outcome(table.path, len(points), len(points) - len(todo), 0)
    say = log or (lambda s: None)
    if res.already:
        say(f"resuming: {res.already} of {res.total} runs already in {table.path}, "
            f"{len(todo)} to run")
    if not todo:
        res.rows = list(table.rows.values())
        return res
    from tqdm import tqdm

    with ExitStack() as stack:
        if cluster is None:
            cluster = stack.enter_context(
                InProcess() if workers == 0 and not scheduler else Cluster(workers, scheduler))
        batches, at = [], 0
        for n in batch_sizes(len(todo), cluster.n_workers or workers or 1, batch):
            batches.append(todo[at:at + n])
            at += n
        args = []
        for b in batches:
            outs = [str(out / run_dir_name(p)) for p in b] if per_run else None
            args.append((run_one, plan.base, plan.fixed, b, plan.duration, plan.control_rate,
                         outs, plot))
        bar = stack.enter_context(tqdm(total=res.total, initial=res.already, unit="run",
                                       desc="sweep", disable=not progress, smoothing=0.1))
        try:
            for i, rows, exc in cluster.map_unordered(run_batch, args):
                if exc is not None:
                    res.failed.append(f"a task of {len(batches[i])} runs failed: "
                                      f"{type(exc).__name__}: {exc}")
                    continue
                table.add(rows)
                res.ran += len(rows)
                bar.update(len(rows))
        except KeyboardInterrupt:
            res.interrupted = True
        finally:
            table.flush()
    res.rows = table.sorted_rows()
    return res
