"""One table of parameters per node, without ROS: specs, rules, parameter files.

Each node lists :class:`ParamSpec` rows. The same rows give the ROS
``ParameterDescriptor`` (:mod:`space_robot_impedance.ros.params`), the start-up
validation (an error that names the parameter and its value), the check of a live
``set``, and the reading of the same YAML parameter files without ROS
(:func:`load_parameter_files`), which the in-process runner and the tests use.
"""

from __future__ import annotations

import difflib
import math
import os
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import yaml

Rule = Callable[[Any], "str | None"]

#: the bound on the magnitude of a double parameter that names none of its own
DEFAULT_LIMIT = 1e6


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
        limit: the largest magnitude of a double or of each element of a double array; a
            double parameter without ``high`` gets :data:`DEFAULT_LIMIT` (no physical
            parameter is unbounded: a huge finite value is a typo, not a scenario).
    """

    name: str
    default: Any
    description: str
    rules: tuple[Rule, ...] = ()
    live: bool = False
    low: float | None = None
    high: float | None = None
    limit: float | None = None

    @property
    def magnitude_limit(self) -> float | None:
        """The bound on the magnitude of the value (of each element of an array), if any."""
        doubles = isinstance(self.default, float) or (
            isinstance(self.default, list) and any(isinstance(x, float) for x in self.default)
        )
        if self.limit is not None or not doubles:
            return self.limit
        return None if self.high is not None else DEFAULT_LIMIT

    def errors(self, value: Any) -> list[str]:
        found = []
        limit = self.magnitude_limit
        if limit is not None:
            values = value if isinstance(value, list) else [value]
            if not all(abs(x) <= limit for x in values if isinstance(x, (int, float))):
                found.append(f"must be within +-{limit:g}")
        if self.low is not None and not value >= self.low:
            found.append(f"must be >= {self.low}")
        if self.high is not None and not value <= self.high:
            found.append(f"must be <= {self.high}")
        found.extend(error for error in (rule(value) for rule in self.rules) if error)
        return found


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


def unit_quaternion(value: Any) -> str | None:
    norm = math.sqrt(sum(x * x for x in value))
    return (
        None if abs(norm - 1.0) <= 1e-3 else f"must be a unit quaternion (its norm is {norm:.6g})"
    )


def nonzero_vector(value: Any) -> str | None:
    return None if any(x != 0 for x in value) else "must not be all zeros"


def fail(name: str, value: Any, problems: Iterable[str]) -> ParameterError:
    return ParameterError(f"parameter '{name}' = {value!r}: {'; '.join(problems)}")


def _same_type(spec: ParamSpec, value: Any) -> bool:
    default = spec.default
    if isinstance(default, bool) or isinstance(value, bool):
        return isinstance(value, bool) and isinstance(default, bool)
    if isinstance(default, list):
        if not isinstance(value, list):
            return False
        kinds = {type(x) for x in default} or {float}
        return all(type(x) in kinds for x in value)
    return type(value) is type(default)


def did_you_mean(name: str, known: Iterable[str]) -> str:
    """``"; did you mean 'x'?"`` with the nearest of ``known`` to ``name``, or ``""``."""
    close = difflib.get_close_matches(name, sorted(known), n=1)
    return f"; did you mean {close[0]!r}?" if close else ""


def validate(
    specs: Iterable[ParamSpec],
    values: dict[str, Any],
    node: str = "",
    foreign: Iterable[str] = (),
) -> dict[str, Any]:
    """Defaults filled in, types and values checked, unknown names refused; names in
    ``foreign`` (another node's parameters, given by a shared ``/**`` section) are left out
    (:func:`foreign_keys` lists them, for a warning).

    Same rules as rclpy's typed parameters: a YAML ``1`` for a ``1.0`` default is an error.
    """
    specs = list(specs)
    known = {spec.name for spec in specs}
    unknown = sorted(set(values) - known - {"use_sim_time"} - set(foreign))
    if unknown:
        raise ParameterError(
            f"unknown parameter '{unknown[0]}'{f' for node {node!r}' if node else ''}"
            f"{did_you_mean(unknown[0], known)}"
        )
    result = {}
    for spec in specs:
        value = values.get(spec.name, spec.default)
        if not _same_type(spec, value):
            raise ParameterError(
                f"parameter '{spec.name}' has the wrong type: expected "
                f"{type(spec.default).__name__} like {spec.default!r} (write floats "
                f"as 1.0), got {value!r}"
            )
        problems = spec.errors(value)
        if problems:
            raise fail(spec.name, value, problems)
        result[spec.name] = value
    return result


def foreign_keys(
    values: dict[str, Any], specs: Iterable[ParamSpec], foreign: Iterable[str]
) -> list[str]:
    """The names in ``values`` that are not this node's but another node's."""
    own = {spec.name for spec in specs}
    return sorted(name for name in set(foreign) - own if name in values)


def _flatten(tree: dict, prefix: str = "") -> dict[str, Any]:
    flat = {}
    for key, value in tree.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            flat.update(_flatten(value, name + "."))
        else:
            flat[name] = value
    return flat


def load_parameter_files(paths: Sequence[str], node: str, shared: bool = True) -> dict[str, Any]:
    """The parameters ``node`` gets from ROS parameter files, as ``--params-file`` gives them.

    Parameters
    ----------
    paths : sequence of str
        The files, layered in order (later files win).
    node : str
        The node's name: its own section and the ``/**`` section apply.
    shared : bool
        False reads the node's own section only, without ``/**``.

    Returns
    -------
    dict
        Parameter name (dotted) to value.

    Raises
    ------
    ParameterError
        A file that is not text, not YAML, or not a parameter file, named with the node.
    """
    values: dict[str, Any] = {}
    for path in paths:
        try:
            with open(path, encoding="utf-8") as handle:
                document = yaml.safe_load(handle) or {}
        except UnicodeDecodeError:
            raise ParameterError(f"parameter file {path}: not a text file (YAML)") from None
        except yaml.YAMLError as error:
            raise ParameterError(f"parameter file {path}: not YAML: {error}") from None
        if not isinstance(document, dict):
            raise ParameterError(f"parameter file {path}: not a mapping of node names")
        for section in ("/**", node, f"/{node}") if shared else (node, f"/{node}"):
            body = document.get(section)
            if body is None:
                continue
            if not isinstance(body, dict) or "ros__parameters" not in body:
                raise ParameterError(
                    f"parameter file {path}: section '{section}' has no ros__parameters"
                )
            values.update(_flatten(body["ros__parameters"] or {}))
    return values


def parameter_files_in(argv: Sequence[str]) -> list[str]:
    """The ``--params-file`` arguments of the ``--ros-args`` sections of a command line,
    in order."""
    files, in_ros_args = [], False
    for i, arg in enumerate(argv):
        if arg == "--ros-args":
            in_ros_args = True
        elif arg == "--":
            in_ros_args = False
        elif in_ros_args and arg == "--params-file" and i + 1 < len(argv):
            files.append(argv[i + 1])
    return files


def check_parameter_files(paths: Sequence[str], node: str, specs: Iterable[ParamSpec]) -> None:
    """Each file on its own, before ROS merges them: it exists, parses, and every value it
    gives ``node`` has the type of its row, so that a wrong type in a later file is never
    silently shadowed. Raises ParameterError naming the file, node, parameter and value."""
    table = {spec.name: spec for spec in specs}
    for path in paths:
        if not os.path.isfile(path):
            raise ParameterError(f"--params-file {path}: no such file")
        values = load_parameter_files([path], node)
        own = set(load_parameter_files([path], node, shared=False))
        for name in sorted(own - set(table) - {"use_sim_time"}):
            raise ParameterError(
                f"parameter file {path}, node {node!r}: unknown parameter '{name}'"
                f"{did_you_mean(name, table)}"
            )
        for name, value in values.items():
            spec = table.get(name)
            if spec is not None and not _same_type(spec, value):
                raise ParameterError(
                    f"parameter file {path}, node {node!r}: parameter '{name}' has the wrong "
                    f"type: expected {type(spec.default).__name__} like {spec.default!r} "
                    f"(write floats as 1.0), got {value!r}"
                )
