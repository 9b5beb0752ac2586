"""Declarative parameter specifications, shared by the pure cores and the ROS nodes.

A :class:`Spec` lists every parameter once (name, default, range, description). The
cores validate plain dicts against it into typed, immutable objects; the ROS nodes build
their ``ParameterDescriptor`` s from the same list, so a range is written in one place.
No ROS import here.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, fields
from functools import cached_property
from typing import Any


class ParameterError(ValueError):
    """A parameter value is refused; the message names the parameter and the allowed range."""

    def __init__(self, name: str, reason: str) -> None:
        super().__init__(f"parameter '{name}': {reason}")
        self.name = name
        self.reason = reason


@dataclass(frozen=True)
class Param:
    """One parameter: its default fixes the type (float, int, bool, str or list of float)."""

    name: str
    default: Any
    description: str
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False  # True: value must be > lo, not >= lo
    length: int | None = None  # for lists: the exact number of elements
    choices: tuple[str, ...] | None = None
    read_only: bool = False  # True: cannot change while the node runs

    @cached_property  # checked on every build of a parameter set (sweeps build one per run)
    def kind(self) -> str:
        d = self.default
        if isinstance(d, bool):
            return "bool"
        if isinstance(d, int):
            return "int"
        if isinstance(d, float):
            return "float"
        if isinstance(d, str):
            return "str"
        return "float_list"

    def range_text(self) -> str:
        """Human-readable allowed range, used in error messages and the docs' parameter tables."""
        if self.choices:
            return "one of " + ", ".join(repr(c) for c in self.choices)
        if self.kind == "str":
            return "a string"
        if self.kind == "bool":
            return "true or false"
        parts = []
        if self.lo is not None:
            parts.append(f"{'>' if self.lo_open else '>='} {self.lo:g}")
        if self.hi is not None:
            parts.append(f"<= {self.hi:g}")
        text = " and ".join(parts) if parts else "any finite value"
        if self.kind == "float_list":
            return f"a list of {self.length} numbers, each {text}"
        return text

    def check(self, value: Any) -> Any:
        """Return ``value`` converted to this parameter's type, or raise ParameterError."""
        kind = self.kind
        if kind == "bool":
            if not isinstance(value, bool):
                raise ParameterError(self.name, f"must be true or false (got {_shown(value)})")
            return value
        if kind == "str":
            if not isinstance(value, str):
                raise ParameterError(self.name, f"must be a string (got {_shown(value)})")
            if self.choices and value not in self.choices:
                raise ParameterError(self.name, f"must be {self.range_text()} (got {_shown(value)})")
            return value
        if kind == "float_list":
            if isinstance(value, (str, bytes)) or not isinstance(value, Iterable):
                raise ParameterError(self.name, f"must be {self.range_text()} (got {_shown(value)})")
            items = list(value)
            if self.length is not None and len(items) != self.length:
                raise ParameterError(
                    self.name, f"must be {self.range_text()} (got {len(items)} elements)"
                )
            return tuple(self._number(v, float) for v in items)
        return self._number(value, int if kind == "int" else float)

    def _number(self, value: Any, typ: type) -> float | int:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ParameterError(self.name, f"must be a number, {self.range_text()} "
                                 f"(got {_shown(value)})")
        try:
            if typ is int and not float(value).is_integer():
                raise ParameterError(self.name, f"must be an integer (got {_shown(value)})")
            v = typ(value)
        except OverflowError:  # an integer beyond float range (YAML has no size limit)
            raise ParameterError(self.name, f"must be finite, {self.range_text()} "
                                 f"(got {_shown(value)})") from None
        if not math.isfinite(v):
            raise ParameterError(self.name, f"must be finite, {self.range_text()} "
                                 f"(got {_shown(value)})")
        bad = (self.lo is not None and (v <= self.lo if self.lo_open else v < self.lo)) or (
            self.hi is not None and v > self.hi
        )
        if bad:
            raise ParameterError(self.name, f"must be {self.range_text()} (got {_shown(value)})")
        return v


def _shown(value: Any, limit: int = 60) -> str:
    """``repr(value)``, cut to ``limit`` characters (a 400-digit integer, a long list)."""
    try:
        text = repr(value)
    except ValueError:  # an integer too long to print
        return f"an integer of about {value.bit_length() * 0.30103:.0f} digits"
    return text if len(text) <= limit else text[: limit - 3] + "..."


class Spec:
    """An ordered set of :class:`Param`."""

    def __init__(self, params: Iterable[Param]) -> None:
        self.params: dict[str, Param] = {p.name: p for p in params}
        self._defaults: dict[str, Any] | None = None

    def __iter__(self):
        return iter(self.params.values())

    def __getitem__(self, name: str) -> Param:
        return self.params[name]

    def closest(self, name: str) -> str | None:
        """The known name nearest to a misspelt ``name`` (difflib's ratio >= 0.6), or None."""
        match = difflib.get_close_matches(name, list(self.params), n=1)
        return match[0] if match else None

    def hint(self, name: str) -> str:
        """"did you mean 'gamma'?" for a misspelt ``name``, else the known names."""
        near = self.closest(name)
        if near:
            return f"did you mean '{near}'?"
        return "known: " + ", ".join(self.params)

    def unknown_text(self, name: str) -> str:
        return "unknown parameter, " + self.hint(name)

    def defaults(self) -> dict[str, Any]:
        # Checked once: the defaults are immutable values (numbers, strings, tuples).
        if self._defaults is None:
            self._defaults = {p.name: p.check(p.default) for p in self}
        return dict(self._defaults)

    def validate(self, values: Mapping[str, Any], *, strict: bool = True) -> dict[str, Any]:
        """Defaults overlaid with ``values``, each checked. Unknown names are refused when strict."""
        out = self.defaults()
        for name, value in values.items():
            if name not in self.params:
                if strict:
                    raise ParameterError(name, self.unknown_text(name))
                continue
            out[name] = self.params[name].check(value)
        return out


def check_fields(obj: Any, spec: Spec) -> None:
    """In a frozen dataclass's ``__post_init__``: check and convert every field by ``spec``."""
    for f in fields(obj):
        object.__setattr__(obj, f.name, spec[f.name].check(getattr(obj, f.name)))


def from_spec(cls: type, spec: Spec, values: Mapping[str, Any], strict: bool = True):
    """A ``cls`` (a dataclass of some of ``spec``'s parameters) from a ROS-style dict."""
    clean = spec.validate(values, strict=strict)
    names = {f.name for f in fields(cls)}
    return cls(**{k: v for k, v in clean.items() if k in names})
