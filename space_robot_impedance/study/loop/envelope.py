"""The robustness envelope: one factor at a time around recommended/case1 with the realistic
sensor (docs/design.md, "Envelope"). Each row either converges by the verdict
(:func:`.verdict.judge`) or is refused before it runs by the planner's feasibility check.
:data:`CASES` are the paper's cases with each sensor profile, judged the same way.
"""

from __future__ import annotations

import tempfile
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ...params.controller import PlanRefused
from ...params.resources import default_urdf
from ...params.scenarios import scenario_files
from .closed_loop import Scenario
from .verdict import Verdict, judge

TABLE_I_MASS, TABLE_I_INERTIA = 140.0, [18.0, 20.0, 22.0]


def scaled_urdf(factor: float, directory: Path | None = None) -> str:
    """The package's URDF with every link's mass and inertia times ``factor`` (the control
    model of a chaser whose masses are off), written to ``directory`` (a temporary one by
    default); returns its path."""
    tree = ET.parse(default_urdf())
    for inertial in tree.getroot().iter("inertial"):
        mass = inertial.find("mass")
        mass.set("value", repr(float(mass.get("value")) * factor))
        inertia = inertial.find("inertia")
        for key, value in inertia.attrib.items():
            inertia.set(key, repr(float(value) * factor))
    directory = Path(directory or tempfile.mkdtemp(prefix="envelope_"))
    path = directory / f"chaser_masses_x{factor:g}.urdf"
    tree.write(path)
    return str(path)


def _target(mass: float) -> dict:
    """A target of ``mass`` with Table I's shape (inertia scaled with the mass)."""
    return {
        "target.mass": mass,
        "target.inertia": [i * mass / TABLE_I_MASS for i in TABLE_I_INERTIA],
    }


@dataclass(frozen=True)
class EnvelopeRow:
    """One factor changed from recommended/case1 (realistic sensor).

    Attributes:
        name: what changed.
        sim, controller: parameter overrides of each node; ``both`` goes to both (``/**``).
        controller_urdf_factor: the control model's link masses times this (1 = the plant's).
        family, case, sensor: the scenario the row starts from.
    """

    name: str
    sim: dict = field(default_factory=dict)
    controller: dict = field(default_factory=dict)
    both: dict = field(default_factory=dict)
    controller_urdf_factor: float = 1.0
    family: str = "recommended"
    case: str = "case1"
    sensor: str = "realistic"


def _axis(*v: float) -> dict:
    return {"grasp.tumble_axis": (np.asarray(v, dtype=float) / np.linalg.norm(v)).tolist()}


ENVELOPE = (
    EnvelopeRow("target mass 10 kg", sim=_target(10.0)),
    EnvelopeRow("target mass 2000 kg", sim=_target(2000.0)),
    EnvelopeRow(
        "grasp offset 1 m off the ee z axis", sim={"target.grasp_offset": [1.0, 0.0, 0.5]}
    ),
    EnvelopeRow("tumble about world x", both=_axis(1, 0, 0)),
    EnvelopeRow("tumble about world y", both=_axis(0, 1, 0)),
    EnvelopeRow("tumble about world z", both=_axis(0, 0, 1)),
    EnvelopeRow("tumble about (1, 1, 1)", both=_axis(1, 1, 1)),
    EnvelopeRow("tumble 0.1 rad/s, 20 s plan", both={"grasp.tumble_rate": 0.1}),
    EnvelopeRow(
        "tumble 0.1 rad/s, planner.duration auto",
        both={"grasp.tumble_rate": 0.1},
        controller={"planner.duration": 0.0},
    ),
    EnvelopeRow("impact error 0.1 rad/s", sim={"grasp.tumble_rate_error": 0.1}),
    EnvelopeRow("control period 5 ms", both={"control_period": 0.005}),
    EnvelopeRow("chaser link masses +10% in the control model", controller_urdf_factor=1.1),
)


# the paper's cases with each sensor profile (the results table of docs/results.md)
CASES = tuple(
    EnvelopeRow(f"{family}/{case}, {sensor} sensor", family=family, case=case, sensor=sensor)
    for family in ("recommended", "paper")
    for case in ("case1", "case2", "impact")
    for sensor in ("ideal", "realistic")
)


@dataclass
class EnvelopeResult:
    """A row's outcome: refused by the planner (``refusal``) or run (``verdict``, and the
    stability report's verdict at the contact configuration, ``report_stable``)."""

    row: EnvelopeRow
    refusal: str | None = None
    verdict: Verdict | None = None
    plan_duration: float | None = None
    report_stable: bool | None = None

    @property
    def outcome(self) -> str:
        if self.refusal is not None:
            return "refused"
        outcome = self.verdict.outcome
        return "NOT converged" if outcome == "not converged" else outcome


def scenario_for(row: EnvelopeRow) -> Scenario:
    """The row's scenario (raises ParameterError when the planner refuses it)."""
    controller = {**row.both, **row.controller}
    if row.controller_urdf_factor != 1.0:
        controller["urdf_path"] = scaled_urdf(row.controller_urdf_factor)
    return Scenario.from_files(
        scenario_files(row.family, row.case, row.sensor), controller, {**row.both, **row.sim}
    )


def run_row(row: EnvelopeRow, duration: float = 35.0) -> EnvelopeResult:
    try:
        scenario = scenario_for(row)
    except PlanRefused as error:  # any other parameter error is a bug of the row: raised
        return EnvelopeResult(row, refusal=str(error))
    report = scenario.stability()
    result = scenario.run(duration)
    verdict = judge(
        result, scenario.sim.robot.velocity_limit, duration, plan_duration=scenario.plan.duration
    )
    return EnvelopeResult(
        row, verdict=verdict, plan_duration=scenario.plan.duration, report_stable=report.stable
    )
