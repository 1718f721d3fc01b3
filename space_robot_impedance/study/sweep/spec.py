"""The sweep file's format: its factors, their grids and draws, and the points they make,
each checked as its nodes would check it (the format is in :mod:`.` ``__init__``)."""

from __future__ import annotations

import hashlib
import itertools
import json
import math
from dataclasses import asdict, dataclass, field, fields, replace
from functools import cache, lru_cache
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from ...params.controller import CONTROLLER_PARAMETERS
from ...params.scenarios import CASES, FAMILIES, SENSOR_PROFILES, scenario_files
from ...params.schema import (
    ParameterError,
    ParamSpec,
    did_you_mean,
    load_parameter_files,
    validate,
)
from ...params.sim import SIM_PARAMETERS
from ...topics import CONTROLLER_NODE, SIM_NODE
from ..loop.verdict import CRITERION_NAMES, VerdictBands

NODE_PARAMETERS: dict[str, tuple[ParamSpec, ...]] = {
    SIM_NODE: tuple(SIM_PARAMETERS),
    CONTROLLER_NODE: tuple(CONTROLLER_PARAMETERS),
}
SCENARIO_FACTORS: dict[str, tuple[str, ...]] = {
    "family": FAMILIES,
    "case": tuple(CASES),
    "sensor": SENSOR_PROFILES,
}
DEFAULT_SCENARIO = {"family": "recommended", "case": "case1", "sensor": "realistic"}
DISTRIBUTIONS = ("uniform", "log_uniform", "normal", "direction")
OUTCOMES = ("converged", "not converged", "too short", "diverged", "refused", "error")


class SweepError(ValueError):
    """A sweep file or a point of it is wrong; the message names the field and the value."""


# --- factors -----------------------------------------------------------------------


@dataclass(frozen=True)
class Factor:
    """One varied quantity.

    Attributes:
        name: as written in the sweep file (``target.grasp_offset[2]``, ``family``).
        parameter: the parameter it sets (``target.grasp_offset``), or a scenario factor.
        component: the element of a list parameter it sets, or None for all of it.
        nodes: the nodes whose parameter it sets (empty for a scenario factor).
        values: a grid factor's values.
        distribution, low, high, mean, std: a Monte Carlo factor's draw.
        scale: the value multiplies the base value (of each element of a vector).
        scale_with: parameters multiplied by new value / base value.
    """

    name: str
    parameter: str
    component: int | None
    nodes: tuple[str, ...]
    values: tuple = ()
    distribution: str | None = None
    low: float | None = None
    high: float | None = None
    mean: float | None = None
    std: float | None = None
    scale: bool = False
    scale_with: tuple[str, ...] = ()

    @property
    def spec(self) -> ParamSpec | None:
        return None if not self.nodes else _spec(self.nodes[0], self.parameter)

    @property
    def columns(self) -> tuple[str, ...]:
        """The results-file columns of its value: one, or one per element of a vector."""
        if self.scale:
            return (f"{self.name} scale",)
        if self.vector:
            return tuple(f"{self.parameter}[{i}]" for i in range(len(self.spec.default)))
        return (self.name,)

    @property
    def vector(self) -> bool:
        """Whether it sets a whole list parameter."""
        spec = self.spec
        return spec is not None and isinstance(spec.default, list) and self.component is None

    @property
    def numeric(self) -> bool:
        """Whether its one column is a number (a figure's axis)."""
        if self.scale:
            return True
        spec = self.spec
        if spec is None or self.vector:
            return False
        default = _element(spec.default, self)
        return isinstance(default, (int, float)) and not isinstance(default, bool)

    @property
    def unit(self) -> str:
        spec = self.spec
        if spec is None or self.scale or "[" not in spec.description:
            return ""
        return spec.description[spec.description.rindex("[") + 1 :].split("]")[0]

    def draw(self, rng: np.random.Generator) -> Any:
        if self.distribution == "uniform":
            return float(rng.uniform(self.low, self.high))
        if self.distribution == "log_uniform":
            return float(math.exp(rng.uniform(math.log(self.low), math.log(self.high))))
        if self.distribution == "normal":
            return float(rng.normal(self.mean, self.std))
        direction = rng.normal(size=len(self.spec.default))
        return tuple(float(x) for x in direction / np.linalg.norm(direction))


@cache
def _spec(node: str, name: str) -> ParamSpec | None:
    return next((s for s in NODE_PARAMETERS[node] if s.name == name), None)


def _route(name: str, where: str) -> tuple[str, int | None, tuple[str, ...]]:
    """``[node/]parameter[[i]]`` -> (parameter, component, nodes), or SweepError."""
    node, _, parameter = name.rpartition("/")
    component = None
    if parameter.endswith("]") and "[" in parameter:
        parameter, _, index = parameter[:-1].partition("[")
        if not index.isdigit():
            raise SweepError(f"{where}: '{name}': the element index must be an integer")
        component = int(index)
    if not node and parameter in SCENARIO_FACTORS:
        if component is not None:
            raise SweepError(f"{where}: '{name}': a scenario factor has no elements")
        return parameter, None, ()
    if node and node not in NODE_PARAMETERS:
        raise SweepError(
            f"{where}: '{name}': unknown node '{node}' (known: {list(NODE_PARAMETERS)})"
        )
    nodes = tuple(n for n in ([node] if node else NODE_PARAMETERS) if _spec(n, parameter))
    if not nodes:
        known = {s.name for specs in NODE_PARAMETERS.values() for s in specs}
        hint = did_you_mean(parameter, known | set(SCENARIO_FACTORS))
        raise SweepError(
            f"{where}: unknown parameter '{parameter}'"
            f"{f' for node {node!r}' if node else ' (in no node table, nor family/case/sensor)'}"
            f"{hint}"
        )
    spec = _spec(nodes[0], parameter)
    if component is not None:
        if not isinstance(spec.default, list):
            raise SweepError(f"{where}: '{name}': '{parameter}' is not a list parameter")
        if component >= len(spec.default):
            raise SweepError(f"{where}: '{name}': '{parameter}' has {len(spec.default)} elements")
    return parameter, component, nodes


def _number(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise SweepError(f"{where} = {value!r}: must be a finite number")
    return float(value)


def _grid_values(body: Any, where: str) -> tuple[tuple, dict]:
    """A grid factor's values (a list, or ``values:``, ``linspace:``, ``geomspace:``)."""
    if isinstance(body, list):
        body = {"values": body}
    if not isinstance(body, dict):
        raise SweepError(f"{where} = {body!r}: must be a list of values or a mapping")
    rest = dict(body)
    given = [key for key in ("values", "linspace", "geomspace") if key in rest]
    if len(given) != 1:
        raise SweepError(f"{where}: give exactly one of values, linspace, geomspace (got {given})")
    key = given[0]
    raw = rest.pop(key)
    if key == "values":
        if not isinstance(raw, list) or not raw:
            raise SweepError(f"{where}.values = {raw!r}: must be a non-empty list")
        return tuple(tuple(v) if isinstance(v, list) else v for v in raw), rest
    if not (isinstance(raw, list) and len(raw) == 3 and isinstance(raw[2], int) and raw[2] >= 1):
        raise SweepError(f"{where}.{key} = {raw!r}: must be [start, stop, count]")
    start, stop = _number(raw[0], f"{where}.{key}[0]"), _number(raw[1], f"{where}.{key}[1]")
    if key == "geomspace" and not (start > 0 and stop > 0):
        raise SweepError(f"{where}.geomspace = {raw!r}: start and stop must be > 0")
    space = np.linspace if key == "linspace" else np.geomspace
    return tuple(float(v) for v in space(start, stop, raw[2])), rest


def _draw_fields(body: Any, where: str, factor: Factor) -> tuple[dict, dict]:
    if not isinstance(body, dict) or "distribution" not in body:
        raise SweepError(f"{where} = {body!r}: must be a mapping with a 'distribution'")
    rest = dict(body)
    kind = rest.pop("distribution")
    if kind not in DISTRIBUTIONS:
        raise SweepError(f"{where}.distribution = {kind!r}: must be one of {list(DISTRIBUTIONS)}")
    if kind == "direction" and not (factor.vector and not factor.scale):
        raise SweepError(
            f"{where}.distribution = 'direction': only for a whole vector parameter (not "
            f"'{factor.name}', nor with scale)"
        )
    if kind != "direction" and not factor.numeric:
        raise SweepError(
            f"{where}.distribution = {kind!r}: '{factor.name}' is not a number (a vector "
            "takes 'direction', or scale: true; a string or a bool only a grid)"
        )
    needs = {"uniform": ("low", "high"), "log_uniform": ("low", "high"), "normal": ("mean", "std")}
    chosen = {"distribution": kind}
    for key in needs.get(kind, ()):
        if key not in rest:
            raise SweepError(f"{where}: distribution {kind!r} needs '{key}'")
        chosen[key] = _number(rest.pop(key), f"{where}.{key}")
    if kind in ("uniform", "log_uniform") and not chosen["low"] < chosen["high"]:
        raise SweepError(f"{where}: low = {chosen['low']} must be < high = {chosen['high']}")
    if kind == "log_uniform" and chosen["low"] <= 0:
        raise SweepError(f"{where}.low = {chosen['low']}: log_uniform needs low > 0")
    if kind == "normal" and chosen["std"] < 0:
        raise SweepError(f"{where}.std = {chosen['std']}: must be >= 0")
    return chosen, rest


def _numeric_default(factor: Factor) -> bool:
    default = factor.spec.default
    values = default if isinstance(default, list) else [default]
    values = [_element(default, factor)] if factor.component is not None else values
    return all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values)


def _element(value: Any, factor: Factor) -> Any:
    return value[factor.component] if factor.component is not None else value


def _factor(name: str, body: Any, where: str, monte_carlo: bool) -> Factor:
    where = f"{where}.{name}"
    if not isinstance(name, str):
        raise SweepError(f"{where}: a factor's name must be a string")
    parameter, component, nodes = _route(name, where)
    scale = body.get("scale", False) if isinstance(body, dict) else False
    if not isinstance(scale, bool):
        raise SweepError(f"{where}.scale = {scale!r}: must be true or false")
    factor = Factor(name, parameter, component, nodes, scale=scale)
    if scale and not (nodes and _numeric_default(factor)):
        raise SweepError(f"{where}: scale: true needs a numeric parameter")
    if isinstance(body, dict):
        body = {k: v for k, v in body.items() if k != "scale"}
    if monte_carlo:
        chosen, rest = _draw_fields(body, where, factor)
        factor = replace(factor, **chosen)
    else:
        values, rest = _grid_values(body, where)
        factor = replace(factor, values=values)
    scale_with = rest.pop("scale_with", [])
    if rest:
        raise SweepError(f"{where}: unknown field '{sorted(rest)[0]}'")
    if not isinstance(scale_with, list):
        raise SweepError(f"{where}.scale_with = {scale_with!r}: must be a list of parameters")
    for other in scale_with:
        _, other_component, other_nodes = _route(other, f"{where}.scale_with")
        if other_component is not None or not other_nodes:
            raise SweepError(f"{where}.scale_with: '{other}' must be a whole node parameter")
    if scale_with and not (factor.numeric and len(factor.columns) == 1) and not factor.scale:
        raise SweepError(f"{where}: scale_with needs a numeric factor")
    return replace(factor, scale_with=tuple(scale_with))


# --- the sweep ---------------------------------------------------------------------


@dataclass(frozen=True)
class SweepPoint:
    """One run of a sweep: its factor values and every node's overrides."""

    index: int
    sample: int
    assignment: tuple[tuple[str, Any], ...]
    family: str
    case: str
    sensor: str
    files: tuple[str, ...]
    sim: dict = field(hash=False)
    controller: dict = field(hash=False)
    seed: int = 0
    duration: float = 35.0
    bands: VerdictBands = VerdictBands()

    @property
    def parameter_files(self) -> list[str]:
        return [*scenario_files(self.family, self.case, self.sensor), *self.files]

    @property
    def key(self) -> str:
        """A digest of everything that determines the run (resume matches it)."""
        what = [self.family, self.case, self.sensor, self.files, self.sim, self.controller]
        what += [self.seed, self.duration, asdict(self.bands)]
        return hashlib.sha1(json.dumps(what, sort_keys=True, default=list).encode()).hexdigest()[
            :16
        ]


@dataclass(frozen=True)
class SweepSpec:
    """A parsed sweep file (:func:`load_sweep`)."""

    name: str
    family: str
    case: str
    sensor: str
    files: tuple[str, ...]
    parameters: tuple[tuple[str, Any], ...]
    duration: float
    seed: int
    bands: VerdictBands
    grid: tuple[Factor, ...]
    grid_mode: str
    monte_carlo: tuple[Factor, ...]
    samples: int

    @property
    def factors(self) -> tuple[Factor, ...]:
        return self.grid + self.monte_carlo

    @property
    def columns(self) -> list[str]:
        """The results file's header."""
        factor_columns = [c for f in self.factors for c in f.columns]
        criteria = [*CRITERION_NAMES, *(f"{name}_ok" for name in CRITERION_NAMES)]
        return [*HEAD_COLUMNS, *factor_columns, *OUTCOME_COLUMNS, *criteria, *METRIC_COLUMNS]

    def grid_assignments(self) -> list[dict[str, Any]]:
        if not self.grid:
            return [{}]
        if self.grid_mode == "cross":
            combos = itertools.product(*(f.values for f in self.grid))
            return [dict(zip((f.name for f in self.grid), combo, strict=True)) for combo in combos]
        return [{f.name: value} for f in self.grid for value in f.values]

    def draws(self) -> list[dict[str, Any]]:
        """The Monte Carlo samples: one generator from the seed, factors drawn in order."""
        if not self.monte_carlo:
            return [{}]
        rng = np.random.default_rng(self.seed)
        return [{f.name: f.draw(rng) for f in self.monte_carlo} for _ in range(self.samples)]

    def points(self) -> list[SweepPoint]:
        """Every point, grid x draws, each checked as its nodes would check it."""
        points = []
        draws = self.draws()
        for sample, draw in enumerate(draws):
            seed = int(np.random.SeedSequence([self.seed, sample]).generate_state(1)[0] >> 1)
            for grid in self.grid_assignments():
                points.append(self._point(len(points), sample, {**grid, **draw}, seed))
        return points

    def _point(self, index: int, sample: int, assignment: dict, seed: int) -> SweepPoint:
        scenario = {"family": self.family, "case": self.case, "sensor": self.sensor}
        for name, value in assignment.items():
            if name in SCENARIO_FACTORS:
                if value not in SCENARIO_FACTORS[name]:
                    raise SweepError(
                        f"point {index}: {name} = {value!r}: must be one of "
                        f"{list(SCENARIO_FACTORS[name])}"
                    )
                scenario[name] = value
        files = [*scenario_files(**scenario), *self.files]
        overrides: dict[str, dict[str, Any]] = {node: {} for node in NODE_PARAMETERS}
        where = f"point {index}"
        for name, value in self.parameters:
            parameter, component, nodes = _route(name, "base.parameters")
            for node in nodes:
                overrides[node][parameter] = value
        by_name = {f.name: f for f in self.factors}
        for name, value in assignment.items():
            factor = by_name[name]
            for node in factor.nodes:
                _apply(factor, value, files, node, overrides, where)
        if "sensor.seed" not in overrides[SIM_NODE]:
            overrides[SIM_NODE]["sensor.seed"] = seed
        for node in NODE_PARAMETERS:
            try:
                _validate(node, {**_file_values(tuple(files), node), **overrides[node]})
            except ParameterError as error:
                shown = ", ".join(f"{k} = {_plain(v)!r}" for k, v in assignment.items())
                raise SweepError(f"{where} ({shown}): {node}: {error}") from None
        return SweepPoint(
            index=index,
            sample=sample,
            assignment=tuple((name, _plain(value)) for name, value in assignment.items()),
            files=self.files,
            sim=overrides[SIM_NODE],
            controller=overrides[CONTROLLER_NODE],
            seed=overrides[SIM_NODE]["sensor.seed"],
            duration=self.duration,
            bands=self.bands,
            **scenario,
        )


@lru_cache(maxsize=64)
def _file_values(files: tuple[str, ...], node: str) -> dict[str, Any]:
    return _validate(node, load_parameter_files(list(files), node))


def _validate(node: str, values: dict[str, Any]) -> dict[str, Any]:
    """As the node checks its parameters (another node's keys left out)."""
    others = [s.name for other, specs in NODE_PARAMETERS.items() if other != node for s in specs]
    return validate(NODE_PARAMETERS[node], values, node, others)


def _plain(value: Any) -> Any:
    return list(value) if isinstance(value, tuple) else value


def _coerce(spec: ParamSpec, value: Any) -> Any:
    """A sweep value as the parameter's type: ints where doubles are meant are fine here
    (linspace and draws make floats; a YAML ``10`` for a mass is meant), a drawn number for
    an integer parameter is rounded."""
    default = spec.default[0] if isinstance(spec.default, list) else spec.default
    if isinstance(default, bool) or isinstance(value, (bool, str)):
        return value
    if isinstance(default, float) and isinstance(value, int):
        return float(value)
    if isinstance(default, int) and isinstance(value, float) and math.isfinite(value):
        return int(round(value))
    return value


def _apply(
    factor: Factor, value: Any, files: list[str], node: str, overrides: dict, where: str
) -> None:
    spec = _spec(node, factor.parameter)
    base = overrides[node].get(
        factor.parameter, _file_values(tuple(files), node)[factor.parameter]
    )
    if factor.scale:
        scaled = _times(_element(base, factor), float(value))
        new = list(base) if factor.component is not None else scaled
        if factor.component is not None:
            new[factor.component] = scaled
    elif factor.distribution == "direction":
        length = float(np.linalg.norm(base))
        new = [length * x for x in value]
    elif factor.component is not None:
        new = list(base)
        new[factor.component] = _coerce(spec, value)
    elif isinstance(value, tuple):
        new = [_coerce(spec, x) for x in value]
    else:
        new = _coerce(spec, value)
    overrides[node][factor.parameter] = new
    for other in factor.scale_with:
        if factor.scale:
            ratio = float(value)
        else:
            old = _element(base, factor)
            if old == 0:
                raise SweepError(f"{where}: {factor.name} scales {other}, but its base value is 0")
            ratio = float(_element(new, factor)) / float(old)
        for other_node in _route(other, "scale_with")[2]:
            current = overrides[other_node].get(
                other, _file_values(tuple(files), other_node)[other]
            )
            overrides[other_node][other] = _times(current, ratio)


def _times(value: Any, ratio: float) -> Any:
    return [float(x) * ratio for x in value] if isinstance(value, list) else float(value) * ratio


def load_sweep(path: str | Path) -> SweepSpec:
    """Parse and check a sweep file (its points are checked by :meth:`SweepSpec.points`)."""
    path = Path(path)
    try:
        document = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as error:
        raise SweepError(f"sweep file {path}: {error}") from None
    if not isinstance(document, dict) or not isinstance(document.get("sweep"), dict):
        raise SweepError(f"sweep file {path}: must be a mapping with a 'sweep' section")
    body = dict(document["sweep"])
    known = {"name", "base", "duration", "seed", "verdict", "grid", "monte_carlo"}
    unknown = sorted(set(body) - known)
    if unknown:
        raise SweepError(f"sweep.{unknown[0]}: unknown field (known: {sorted(known)})")
    base = dict(body.get("base") or {})
    scenario = {}
    for key, default in DEFAULT_SCENARIO.items():
        scenario[key] = base.pop(key, default)
        if scenario[key] not in SCENARIO_FACTORS[key]:
            raise SweepError(
                f"sweep.base.{key} = {scenario[key]!r}: must be one of "
                f"{list(SCENARIO_FACTORS[key])}"
            )
    files = tuple(str((path.parent / f).resolve()) for f in base.pop("files", []) or [])
    for file in files:
        if not Path(file).is_file():
            raise SweepError(f"sweep.base.files: {file}: no such file")
    parameters = base.pop("parameters", {}) or {}
    if not isinstance(parameters, dict):
        raise SweepError(f"sweep.base.parameters = {parameters!r}: must be a mapping")
    for name in parameters:
        _route(name, "sweep.base.parameters")
    if base:
        raise SweepError(f"sweep.base.{sorted(base)[0]}: unknown field")
    duration = _number(body.get("duration", 35.0), "sweep.duration")
    if duration <= 0:
        raise SweepError(f"sweep.duration = {duration}: must be > 0")
    seed = body.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise SweepError(f"sweep.seed = {seed!r}: must be an integer >= 0")
    verdict = body.get("verdict") or {}
    names = {f.name for f in fields(VerdictBands)}
    for key, value in verdict.items():
        if key not in names:
            raise SweepError(f"sweep.verdict.{key}: unknown band (known: {sorted(names)})")
        _number(value, f"sweep.verdict.{key}")
    bands = VerdictBands(**{k: float(v) for k, v in verdict.items()})
    grid_body = body.get("grid") or {}
    mode = grid_body.get("mode", "cross")
    if mode not in ("cross", "one_at_a_time"):
        raise SweepError(f"sweep.grid.mode = {mode!r}: must be 'cross' or 'one_at_a_time'")
    grid = tuple(
        _factor(name, value, "sweep.grid.factors", False)
        for name, value in (grid_body.get("factors") or {}).items()
    )
    mc_body = body.get("monte_carlo") or {}
    monte_carlo = tuple(
        _factor(name, value, "sweep.monte_carlo.factors", True)
        for name, value in (mc_body.get("factors") or {}).items()
    )
    samples = mc_body.get("samples", 1 if not monte_carlo else None)
    if isinstance(samples, bool) or not isinstance(samples, int) or samples < 1:
        raise SweepError(f"sweep.monte_carlo.samples = {samples!r}: must be an integer >= 1")
    if not grid and not monte_carlo:
        raise SweepError(
            f"sweep file {path}: no factors (give grid.factors or monte_carlo.factors)"
        )
    seen: set[tuple[str, int | None]] = set()
    for factor in grid + monte_carlo:
        for node in factor.nodes or ("",):
            what = (node, factor.parameter, factor.component)
            if what in seen:
                raise SweepError(f"factor '{factor.name}': its parameter is varied twice")
            seen.add(what)
    return SweepSpec(
        name=str(body.get("name") or path.stem),
        **scenario,
        files=files,
        parameters=tuple(parameters.items()),
        duration=duration,
        seed=seed,
        bands=bands,
        grid=grid,
        grid_mode=mode,
        monte_carlo=monte_carlo,
        samples=samples,
    )


# --- one point -----------------------------------------------------------------------

HEAD_COLUMNS = ("point", "key", "sample", "seed")
OUTCOME_COLUMNS = ("outcome", "converged", "diverged", "why")
METRIC_COLUMNS = (
    "final_twist_error_linear",
    "final_twist_error_angular",
    "final_pose_error_linear",
    "final_pose_error_angular",
    "peak_twist_error_linear",
    "peak_pose_error_linear",
    "peak_joint_rate_ratio",
    "saturated_fraction",
    "final_estimated_mass",
    "plan_duration",
    "report_stable",
    "spectral_radius",
    "wall_time",
)
