"""ROS shell helper: declare a :class:`~ssmr_common.params.Spec` on an rclpy node.

The only module of ssmr_common that imports rclpy; the cores never import it.
Descriptors carry the description, the range (``FloatingPointRange`` / ``IntegerRange``
where one exists) and the allowed values; every change is validated again, as a whole,
by the same spec and the typed object's consistency checks, in the on-set callback, so
a refused change leaves the running value untouched and the caller gets the reason.

Types stay those of the spec: YAML and ``ros2 param set`` write ``4`` for ``4.0`` and
``[0, 1, 0]`` for ``[0.0, 1.0, 0.0]``; such a value is converted to the declared type
(before declaring, and in a pre-set callback), so ``gamma`` stays a double (``describe``
and ``dump`` say so) and a value of another type is refused. A name given in a parameter
file or with ``-p`` that the node does not declare is reported with the closest known name.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from typing import Any

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.node import Node
from rclpy.parameter import Parameter

from ssmr_common.params import Param, ParameterError, Spec
from ssmr_common.yaml_params import is_builtin_param


def descriptor(p: Param) -> ParameterDescriptor:
    d = ParameterDescriptor(
        description=p.description,
        additional_constraints=p.range_text(),
        read_only=p.read_only,
        # The spec checks types itself, with a message naming the parameter (rclpy's does
        # not), and accepts 8 for 8.0 and [0, 1, 0] for [0.0, 1.0, 0.0] as YAML writes them.
        dynamic_typing=True,
    )
    if p.kind in ("float", "int") and (p.lo is not None or p.hi is not None):
        lo = -sys.float_info.max if p.lo is None else p.lo
        hi = sys.float_info.max if p.hi is None else p.hi
        if p.kind == "float":
            # ROS ranges are closed; an open bound (> 0) is enforced by the spec.
            d.floating_point_range = [FloatingPointRange(from_value=float(lo), to_value=float(hi))]
        else:
            d.integer_range = [IntegerRange(from_value=int(lo), to_value=int(min(hi, 2**62)))]
    return d


_TYPES = {"bool": Parameter.Type.BOOL, "int": Parameter.Type.INTEGER,
          "float": Parameter.Type.DOUBLE, "str": Parameter.Type.STRING,
          "float_list": Parameter.Type.DOUBLE_ARRAY}


def coerce(p: Param, value: Any) -> Any:
    """``value`` in ``p``'s type when it is the same number written another way, else as is.

    4 -> 4.0 for a double, [0, 1, 0] -> [0.0, 1.0, 0.0] for a list of doubles, 3.0 -> 3 for
    an integer; anything else is left for the spec to refuse with its message.
    """
    def number(v: Any) -> bool:
        return isinstance(v, (int, float)) and not isinstance(v, bool)

    if p.kind == "float" and number(value):
        return float(value)
    if p.kind == "int" and number(value) and float(value).is_integer():
        return int(value)
    if (p.kind == "float_list" and not isinstance(value, (str, bytes))
            and hasattr(value, "__len__") and all(number(v) for v in value)):
        return [float(v) for v in value]
    return value


def declare_spec(node: Node, spec: Spec) -> dict[str, Any]:
    """Declare every parameter of ``spec``; returns the values as given (not yet validated)."""
    overrides = getattr(node, "_parameter_overrides", {})
    values = {}
    for p in spec:
        if node.has_parameter(p.name):  # declared by an earlier configure: as it is now
            values[p.name] = node.get_parameter(p.name).value
            continue
        value = list(p.default) if p.kind == "float_list" else p.default
        if p.name in overrides:
            value = coerce(p, overrides[p.name].value)
        try:
            node.declare_parameter(p.name, value, descriptor(p), ignore_override=True)
        except (InvalidParameterValueException, InvalidParameterTypeException):
            # rclpy's own range check on the override: say it in the spec's words.
            raise ParameterError(p.name, f"must be {p.range_text()} (got {value!r})") from None
        values[p.name] = node.get_parameter(p.name).value
    for name in overrides:
        if name not in spec.params and not is_builtin_param(name):
            node.get_logger().warning(f"parameter '{name}' (from a parameter file or -p)"
                                      f" ignored: {node.get_name()} has no such parameter; "
                                      + spec.hint(name))
    return values


class ParameterGuard:
    """Validates each change against the whole parameter set before it is accepted.

    ``build(values)`` turns a full dict of values into the typed object (raising
    :class:`ParameterError`); ``apply(obj, values)`` is called after a successful change.
    """

    def __init__(self, node: Node, spec: Spec, build: Callable[[dict[str, Any]], Any],
                 apply: Callable[[Any, dict[str, Any]], None]) -> None:
        self._node = node
        self._spec = spec
        self._build = build
        self._apply = apply
        raw = declare_spec(node, spec)
        self.values = spec.validate(raw)  # raises ParameterError: refused at start-up
        self.obj = build(self.values)
        self._pending: tuple[Any, dict[str, Any]] | None = None
        node.add_pre_set_parameters_callback(self._pre_set)
        node.add_on_set_parameters_callback(self._on_set)
        node.add_post_set_parameters_callback(self._post_set)

    def close(self) -> None:
        """Stop guarding (a managed node's cleanup); the parameters stay declared."""
        self._node.remove_pre_set_parameters_callback(self._pre_set)
        self._node.remove_on_set_parameters_callback(self._on_set)
        self._node.remove_post_set_parameters_callback(self._post_set)

    def _pre_set(self, params: list[Parameter]) -> list[Parameter]:
        out = []
        for prm in params:
            spec = self._spec.params.get(prm.name)
            if spec is not None and prm.type_ != Parameter.Type.NOT_SET:
                value = coerce(spec, prm.value)
                if value is not prm.value:
                    prm = Parameter(prm.name, value=value)
            out.append(prm)
        return out

    def _on_set(self, params) -> SetParametersResult:
        candidate = dict(self.values)
        try:
            for prm in params:
                if prm.name not in self._spec.params:
                    continue  # e.g. use_sim_time, handled by rclpy
                candidate[prm.name] = self._spec[prm.name].check(prm.value)
            obj = self._build(candidate)
        except ParameterError as exc:
            # rclpy has already set the (dynamically typed) descriptors to the refused
            # values' types; they keep the declared ones.
            for prm in params:
                if prm.name in self._spec.params:
                    self._node.describe_parameter(prm.name).type = \
                        _TYPES[self._spec[prm.name].kind].value
            self._node.get_logger().warning(f"refused: {exc}")
            return SetParametersResult(successful=False, reason=str(exc))
        self._pending = (obj, candidate)
        return SetParametersResult(successful=True)

    def _post_set(self, params) -> None:
        if self._pending is None:
            return
        self.obj, self.values = self._pending
        self._pending = None
        self._apply(self.obj, self.values)


class Listened:
    """Whether a publisher has subscribers, re-asked at most every ``period`` s (wall).

    Serializing a message nobody takes is the largest avoidable cost per sample; asking the
    graph on every message would cost almost as much.
    """

    def __init__(self, publisher, period: float = 0.5) -> None:
        import time

        self._pub = publisher
        self._period = period
        self._clock = time.monotonic
        self._next = 0.0
        self._value = True

    def __bool__(self) -> bool:
        now = self._clock()
        if now >= self._next:
            self._value = self._pub.get_subscription_count() > 0
            self._next = now + self._period
        return self._value
