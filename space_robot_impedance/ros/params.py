"""ROS side of the parameter tables: declaration with descriptors, live updates."""

from __future__ import annotations

import array
from collections.abc import Callable, Iterable
from typing import Any

from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor, SetParametersResult
from rclpy.exceptions import (
    InvalidParameterTypeException,
    InvalidParameterValueException,
    ParameterUninitializedException,
)
from rclpy.node import Node
from rclpy.parameter import Parameter

from ..params.schema import ParameterError, ParamSpec, fail, foreign_keys, validate


def descriptor(spec: ParamSpec) -> ParameterDescriptor:
    result = ParameterDescriptor(description=spec.description, read_only=not spec.live)
    if spec.low is not None and spec.high is not None and isinstance(spec.default, float):
        result.floating_point_range = [
            FloatingPointRange(from_value=float(spec.low), to_value=float(spec.high), step=0.0)
        ]
    return result


def _plain(value: Any) -> Any:
    return (
        list(value)
        if isinstance(value, (list, tuple, array.array)) or type(value).__name__ == "ndarray"
        else value
    )


def declare_and_read(
    node: Node, specs: Iterable[ParamSpec], foreign: Iterable[ParamSpec] = ()
) -> dict[str, Any]:
    """Declare every parameter with its descriptor and return the validated values.

    Raises ParameterError naming the first bad parameter: a wrong type, a bad value, or a
    key in the parameter file that no row declares. A key of another node's table
    (``foreign``: a shared ``/**`` section, a key in the wrong node's section) is warned
    about and ignored.
    """
    specs = list(specs)
    values = {}
    for spec in specs:
        try:
            node.declare_parameter(spec.name, spec.default, descriptor(spec))
        except InvalidParameterValueException:  # outside the descriptor's range
            given = _plain(node._parameter_overrides[spec.name].value)
            raise fail(spec.name, given, spec.errors(given)) from None
        except InvalidParameterTypeException:
            given = getattr(node, "_parameter_overrides", {}).get(spec.name)
            raise ParameterError(
                f"parameter '{spec.name}' has the wrong type: expected "
                f"{type(spec.default).__name__} "
                f"like {spec.default!r} (write floats as 1.0), got "
                f"{_plain(given.value) if given is not None else '?'!r}"
            ) from None
        try:
            values[spec.name] = _plain(node.get_parameter(spec.name).value)
        except ParameterUninitializedException:  # e.g. `-p name:=[]`: an empty list has no type
            example = spec.default[:2] if isinstance(spec.default, list) else spec.default
            raise ParameterError(
                f"parameter '{spec.name}' was given no value of a type (an empty list has none "
                f"in ROS): give a value like {example!r}, or leave it out"
            ) from None
    # what the parameter files set, declared or not (rclpy keeps undeclared ones aside)
    overrides = {
        name: _plain(p.value)
        for name, p in getattr(node, "_parameter_overrides", {}).items()
        if not name.startswith("qos_overrides.")
    }
    others = [spec.name for spec in foreign]
    for name in foreign_keys(overrides, specs, others):
        node.get_logger().warning(
            f"parameter '{name}' is not {node.get_name()}'s (another node of this package "
            "reads it): ignored"
        )
    return validate(specs, {**values, **overrides}, node.get_name(), others)


def current_values(node: Node, specs: Iterable[ParamSpec]) -> dict[str, Any]:
    """The declared parameters' current values (live updates included), validated."""
    specs = list(specs)
    values = {spec.name: _plain(node.get_parameter(spec.name).value) for spec in specs}
    return validate(specs, values, node.get_name())


def live_update_validator(
    specs: Iterable[ParamSpec],
    cross_check: Callable[[dict[str, Any]], str | None] | None = None,
    current: Callable[[], dict[str, Any]] | None = None,
):
    """An ``on_set_parameters`` callback that refuses bad values of live parameters.

    ``cross_check`` sees the values after the update (``current()`` merged with the
    request) and may refuse the combination with a reason.
    """
    table = {spec.name: spec for spec in specs}

    def check(parameters: list[Parameter]) -> SetParametersResult:
        merged = dict(current()) if current else {}
        for parameter in parameters:
            spec = table.get(parameter.name)
            if spec is None or not spec.live:
                continue  # rclpy itself refuses read-only and undeclared parameters
            value = _plain(parameter.value)
            problems = spec.errors(value)
            if problems:
                return SetParametersResult(
                    successful=False, reason=str(fail(spec.name, value, problems))
                )
            merged[spec.name] = value
        if cross_check:
            problem = cross_check(merged)
            if problem:
                return SetParametersResult(successful=False, reason=problem)
        return SetParametersResult(successful=True)

    return check
