"""One table of parameters per node: declaration with descriptors, validation, live updates.

Each node lists :class:`ParamSpec` rows. The same rows give the ``ParameterDescriptor``
(description with units, ranges, read-only unless ``live``), the start-up validation
(an error that names the parameter and its value) and the check of a live ``set``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Callable, Iterable

from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor, SetParametersResult
from rclpy.exceptions import InvalidParameterTypeException
from rclpy.node import Node
from rclpy.parameter import Parameter

Rule = Callable[[Any], "str | None"]


class ParameterError(ValueError):
    """A parameter has a wrong name, type or value; the message names it and the value."""


@dataclass(frozen=True)
class ParamSpec:
    """One parameter.

    Attributes:
        name: ROS name; dots nest it in the YAML file (``target.mass``).
        default: the default, which also fixes the type (write floats as ``1.0``).
        description: what it is, with units.
        rules: checks returning an error text, or None when the value is fine.
        live: may be changed while the node runs (validated again on every set).
        low, high: bounds of a scalar double, also published in the descriptor.
    """

    name: str
    default: Any
    description: str
    rules: tuple[Rule, ...] = ()
    live: bool = False
    low: float | None = None
    high: float | None = None

    def errors(self, value: Any) -> list[str]:
        found = []
        if self.low is not None and not value >= self.low:
            found.append(f"must be >= {self.low}")
        if self.high is not None and not value <= self.high:
            found.append(f"must be <= {self.high}")
        found.extend(error for error in (rule(value) for rule in self.rules) if error)
        return found

    def descriptor(self) -> ParameterDescriptor:
        descriptor = ParameterDescriptor(description=self.description, read_only=not self.live)
        if self.low is not None and self.high is not None and isinstance(self.default, float):
            descriptor.floating_point_range = [FloatingPointRange(
                from_value=float(self.low), to_value=float(self.high), step=0.0)]
        return descriptor


# --- rules -------------------------------------------------------------------------

def finite(value: Any) -> str | None:
    values = value if isinstance(value, (list, tuple)) else [value]
    return None if all(math.isfinite(x) for x in values) else "must be finite"


def length(n: int) -> Rule:
    return lambda value: None if len(value) == n else f"must have {n} elements, has {len(value)}"


def each(predicate: Callable[[float], bool], text: str) -> Rule:
    return lambda value: None if all(predicate(x) for x in value) else text


def positive(value: Any) -> str | None:
    return None if value > 0 else "must be > 0"


def non_negative(value: Any) -> str | None:
    return None if value >= 0 else "must be >= 0"


def one_of(*choices: str) -> Rule:
    return lambda value: None if value in choices else f"must be one of {list(choices)}"


def nonzero_vector(value: Any) -> str | None:
    return None if any(x != 0 for x in value) else "must not be all zeros"


# --- node side ---------------------------------------------------------------------

def _fail(spec_name: str, value: Any, problems: Iterable[str]) -> ParameterError:
    return ParameterError(f"parameter '{spec_name}' = {value!r}: {'; '.join(problems)}")


def declare_and_read(node: Node, specs: Iterable[ParamSpec]) -> dict[str, Any]:
    """Declare every parameter, reject unknown keys, validate; return ``{name: value}``.

    Raises ParameterError naming the first bad parameter (wrong type, bad value, or a
    key in the parameter file that no row declares).
    """
    specs = list(specs)
    values = {}
    for spec in specs:
        try:
            node.declare_parameter(spec.name, spec.default, spec.descriptor())
        except InvalidParameterTypeException as error:
            raise ParameterError(
                f"parameter '{spec.name}' has the wrong type: expected "
                f"{type(spec.default).__name__} like {spec.default!r} (write floats as 1.0), "
                f"got {error.parameter.value!r}") from None
        value = node.get_parameter(spec.name).value
        if isinstance(value, (list, tuple)) or type(value).__name__ == "ndarray":
            value = list(value)
        problems = spec.errors(value)
        if problems:
            raise _fail(spec.name, value, problems)
        values[spec.name] = value
    known = {spec.name for spec in specs} | {"use_sim_time"}
    overrides = getattr(node, "_parameter_overrides", {})  # what the parameter file set
    unknown = sorted(name for name in overrides
                     if name not in known and not name.startswith("qos_overrides."))
    if unknown:
        raise ParameterError(f"unknown parameter '{unknown[0]}' for node '{node.get_name()}' "
                             f"(known: {', '.join(sorted(known))})")
    return values


def live_update_validator(specs: Iterable[ParamSpec],
                          cross_check: Callable[[dict[str, Any]], str | None] | None = None,
                          current: Callable[[], dict[str, Any]] | None = None):
    """An ``on_set_parameters`` callback: refuse read-only names and bad values.

    ``cross_check`` sees the values after the update (``current()`` merged with the
    request) and may refuse combinations.
    """
    table = {spec.name: spec for spec in specs}

    def validate(parameters: list[Parameter]) -> SetParametersResult:
        merged = dict(current()) if current else {}
        for parameter in parameters:
            spec = table.get(parameter.name)
            if spec is None or not spec.live:
                continue  # rclpy itself refuses read-only and undeclared parameters
            value = parameter.value
            if isinstance(value, (list, tuple)) or type(value).__name__ == "ndarray":
                value = list(value)
            problems = spec.errors(value)
            if problems:
                return SetParametersResult(successful=False,
                                           reason=str(_fail(spec.name, value, problems)))
            merged[spec.name] = value
        if cross_check:
            problem = cross_check(merged)
            if problem:
                return SetParametersResult(successful=False, reason=problem)
        return SetParametersResult(successful=True)

    return validate


@dataclass
class Counter:
    """Named event counters a node reports on its status topic."""

    counts: dict[str, int] = field(default_factory=dict)

    def add(self, name: str, n: int = 1) -> int:
        self.counts[name] = self.counts.get(name, 0) + n
        return self.counts[name]
