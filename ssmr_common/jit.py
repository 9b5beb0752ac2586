"""One source, two paths: the cores' plain functions, run as Python or compiled by numba.

The pure cores mark their hot functions, written over floats, ints and NamedTuples of them
(numba's nopython subset), with :func:`jitable`. That only registers the function and returns
it unchanged: called from Python it is the same function at the same cost, and a module that
uses it (a node) never imports numba.

The offline tools wrap their top-level loops with :func:`compile_fast`. When numba can be
imported and ``SSMR_NUMBA`` is not ``0``, that registers every marked function with
``numba.extending.register_jitable`` (so compiled code can call it, from any module, through
chains of such calls) and returns ``numba.njit(cache=True)(fn)``; otherwise it returns ``fn``
itself and the loop runs as plain Python, with the same results to the bit.

The cache. numba keys a cached function on its own source file only, not on the files of the
functions it calls: an edited plant would be served stale from a cached loop. So every
compiled function gets a cache directory of its own key, ``ROOT/ssmr-<hash>``, hashed from the
source files of every module holding a function it can reach (followed through the globals
its code names), the values of the constants it reads, this file, and the versions of
Python, numba, llvmlite and numpy. ``ROOT`` is ``$SSMR_NUMBA_CACHE_DIR``, else
``$NUMBA_CACHE_DIR``, else ``$XDG_CACHE_HOME/ssmr_stabilizer/numba`` (``~/.cache/...``). The
eight most recently used key directories are kept; older ones are removed. If no directory
is writable the functions are compiled without a cache (at every process start).
"""

from __future__ import annotations

import hashlib
import os
import shutil
import sys
import types
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

F = TypeVar("F", bound=Callable[..., Any])

#: Marked functions, by ``module.qualname``.
REGISTRY: dict[str, Callable[..., Any]] = {}
_MARK = "__ssmr_jitable__"
KEEP_CACHES = 8  # key directories kept under the cache root

_numba: Any = None  # the numba module once imported and active
_reason: str | None = None  # why the pure-Python path is active (None: not decided yet)
_REGISTERED = "__ssmr_registered__"  # set on a function once numba knows it
_INLINE = "__ssmr_inline__"  # jitable(inline=True)


def jitable(fn: F | None = None, *, inline: bool = False) -> Any:
    """Mark ``fn`` as a core function numba may compile; returns ``fn`` itself.

    ``@jitable(inline=True)``: compiled code gets the function's body in place of a call
    (numba's ``inline='always'``, at its IR level). For the few functions that take and
    return large NamedTuples once per step (``law_compute``, ``plant_step``): a call passes
    every field as an argument, which costs more than their arithmetic (issue 20: the paper
    loop at 47 % of C's speed with calls, 80 % inlined). Compiling them takes longer.
    """
    if fn is None:
        return lambda f: jitable(f, inline=inline)
    setattr(fn, _MARK, True)
    if inline:
        setattr(fn, _INLINE, True)
    REGISTRY[f"{fn.__module__}.{fn.__qualname__}"] = fn
    if _numba is not None:  # marked after numba became active: register at once
        _register(fn)
    return fn


def _register(fn: Callable[..., Any]) -> None:
    if not getattr(fn, _REGISTERED, False):  # once per function object (a reload makes new ones)
        if getattr(fn, _INLINE, False):
            _numba.extending.register_jitable(inline="always")(fn)
        else:
            _numba.extending.register_jitable(fn)
        setattr(fn, _REGISTERED, True)


def _activate() -> Any:
    """numba, imported and with every marked function registered; None for pure Python."""
    global _numba, _reason
    if _numba is not None or _reason is not None:
        return _numba
    if os.environ.get("SSMR_NUMBA", "") == "0":
        _reason = "SSMR_NUMBA=0"
        return None
    try:
        import numba
        import numba.extending
    except Exception as exc:  # noqa: BLE001 - any failure to load it means: pure Python
        _reason = f"numba not importable: {type(exc).__name__}: {exc}"
        return None
    _numba = numba
    import warnings

    # numba's own pedantic check of the IR after inlining (jitable(inline=True)) warns about
    # variables it renamed; the results are checked bit for bit against the interpreter.
    warnings.filterwarnings("ignore", category=numba.core.errors.NumbaIRAssumptionWarning)
    for fn in list(REGISTRY.values()):
        _register(fn)
    return _numba


def enabled() -> bool:
    """True when :func:`compile_fast` compiles with numba (imports numba to find out)."""
    return _activate() is not None


def active() -> bool:
    """True when numba is already imported and active here (never imports it): callers that
    gain from compiling only once numba's start-up is paid anyway."""
    return _numba is not None


def describe() -> str:
    """One line for a log: which path runs, and where the compiled code is cached."""
    nb = _activate()
    if nb is None:
        return f"pure Python ({_reason})"
    root = cache_root()
    return f"numba {nb.__version__}, cache {root if root else 'off (no writable directory)'}"


def is_compiled(fn: Any) -> bool:
    """True for a function that :func:`compile_fast` compiled (a numba dispatcher)."""
    return hasattr(fn, "py_func") and hasattr(fn, "signatures")


# -- the cache -----------------------------------------------------------------------------
def cache_root() -> Path | None:
    """The writable directory holding the key directories, or None (no cache)."""
    for var in ("SSMR_NUMBA_CACHE_DIR", "NUMBA_CACHE_DIR"):
        if os.environ.get(var):
            root = Path(os.environ[var]).expanduser()
            break
    else:
        base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
        root = Path(base).expanduser() / "ssmr_stabilizer" / "numba"
    try:
        root.mkdir(parents=True, exist_ok=True)
        probe = root / f".probe-{os.getpid()}"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError:
        return None
    return root


def _code_names(code: types.CodeType) -> set[str]:
    names = set(code.co_names)
    for const in code.co_consts:
        if isinstance(const, types.CodeType):
            names |= _code_names(const)
    return names


def reachable(fn: Callable[..., Any]) -> tuple[list[Callable[..., Any]], dict[str, Any]]:
    """The marked functions ``fn`` can call (itself first) and the other globals they read.

    Followed through the names in their code: a global that is a marked function, or an
    attribute of a global module that is one (``friction.coulomb_piece``).
    """
    funcs: dict[int, Callable[..., Any]] = {}
    others: dict[str, Any] = {}
    stack = [fn]
    while stack:
        f = stack.pop()
        if id(f) in funcs:
            continue
        funcs[id(f)] = f
        g = f.__globals__
        names = _code_names(f.__code__)
        for name in sorted(names):
            if name not in g:
                continue
            obj = g[name]
            if getattr(obj, _MARK, False):
                stack.append(obj)
            elif isinstance(obj, types.ModuleType):
                for attr in sorted(names):
                    sub = getattr(obj, attr, None)
                    if getattr(sub, _MARK, False):
                        stack.append(sub)
            elif not callable(obj) or isinstance(obj, type):
                others[f"{f.__module__}.{name}"] = obj
    return list(funcs.values()), others


def _file_of(obj: Any) -> str | None:
    mod = sys.modules.get(getattr(obj, "__module__", "") or "")
    return getattr(mod, "__file__", None)


def cache_key(fn: Callable[..., Any]) -> str:
    """Hash of everything the compiled ``fn`` depends on (see the module docstring)."""
    import llvmlite
    import numpy

    funcs, others = reachable(fn)
    files = {_file_of(f) for f in funcs}
    files |= {_file_of(o) for o in others.values() if isinstance(o, type)}
    files.add(__file__)
    h = hashlib.sha256()
    for v in (sys.version, _numba.__version__, llvmlite.__version__, numpy.__version__):
        h.update(v.encode() + b"\0")
    for f in sorted(p for p in files if p):
        h.update(f.encode() + b"\0" + Path(f).read_bytes() + b"\0")
    for name in sorted(others):  # constants frozen into the compiled code
        o = others[name]
        if isinstance(o, (bool, int, float, str, tuple)) or o is None:
            h.update(f"{name}={o!r}".encode() + b"\0")
    return h.hexdigest()[:16]


def cache_dir(fn: Callable[..., Any]) -> Path | None:
    """The directory numba caches the compiled ``fn`` in (None: no cache, or pure Python)."""
    if _activate() is None:
        return None
    root = cache_root()
    return None if root is None else root / f"ssmr-{cache_key(fn)}"


def _prune(root: Path, keep: Path) -> None:
    """Remove all but the KEEP_CACHES most recently used key directories."""
    try:
        dirs = sorted((d for d in root.glob("ssmr-*") if d.is_dir() and d != keep),
                      key=lambda d: d.stat().st_mtime, reverse=True)
    except OSError:
        return
    for d in dirs[KEEP_CACHES - 1:]:
        shutil.rmtree(d, ignore_errors=True)


def compile_fast(fn: F, **options: Any) -> F:
    """``numba.njit(cache=True, **options)(fn)`` with its own cache key; ``fn`` itself for
    pure Python. ``options``: numba's, e.g. ``error_model="numpy"`` (a division by zero
    gives inf or nan as IEEE 754 says instead of raising: no test before each division)."""
    nb = _activate()
    if nb is None:
        return fn
    where = cache_dir(fn)
    if where is None:
        return nb.njit(cache=False, **options)(fn)
    try:
        where.mkdir(parents=True, exist_ok=True)
        os.utime(where)  # most recently used: kept by _prune
    except OSError:
        return nb.njit(cache=False, **options)(fn)
    _prune(where.parent, where)
    # numba fixes a function's cache directory when caching is enabled (at decoration).
    old = nb.config.CACHE_DIR
    nb.config.CACHE_DIR = str(where)
    try:
        return nb.njit(cache=True, **options)(fn)
    except RuntimeError:  # numba cannot cache it (no source file: python -c, a notebook)
        return nb.njit(cache=False, **options)(fn)
    finally:
        nb.config.CACHE_DIR = old


# -- calling a compiled function ----------------------------------------------------------
_SCALARS = frozenset((float, int, bool))


def _kind(a: Any) -> Any:
    """What numba's type of ``a`` depends on, cheaply; None where not known here."""
    t = type(a)
    if t in _SCALARS:
        return t
    if isinstance(a, tuple):  # a NamedTuple of scalars (the cores' constants and states)
        kinds = tuple(map(type, a))
        return (t, kinds) if _SCALARS.issuperset(kinds) else None
    if t.__name__ == "ndarray":
        f = a.flags
        return (t, a.dtype.str, a.ndim, f.c_contiguous, f.f_contiguous, f.writeable, f.aligned)
    return None


class Direct:
    """A compiled function called without numba's typing of its arguments where it can be.

    numba's dispatcher types every argument at every call; a NamedTuple it types field by
    field, in Python (the closed loop's seven, 144 fields: about 25 us a call, 4 us
    through the compiled wrapper). Here a call whose arguments have the kinds (types, and
    for arrays dtype, dimensions, layout and flags) of an earlier call goes straight to the
    compiled wrapper numba chose for that one; any other call goes through the dispatcher.
    """

    def __init__(self, fn: Callable[..., Any]) -> None:
        self.fn = fn
        self._entries: dict[tuple, Callable[..., Any]] = {}

    def __call__(self, *args: Any) -> Any:
        key = tuple(map(_kind, args))
        entry = self._entries.get(key)
        if entry is not None:
            return entry(*args)
        out = self.fn(*args)
        if None not in key:
            try:
                sig = tuple(self.fn.typeof_pyval(a) for a in args)
                self._entries[key] = self.fn.overloads[sig].entry_point
            except (AttributeError, KeyError):  # another numba: the dispatcher each time
                self._entries[key] = self.fn
        return out


def direct(fn: F) -> F:
    """``fn`` (from :func:`compile_fast`) as a :class:`Direct` when compiled, else itself."""
    return Direct(fn) if is_compiled(fn) else fn  # type: ignore[return-value]
