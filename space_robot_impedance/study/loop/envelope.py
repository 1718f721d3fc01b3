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
from .identification import IdentificationError, identification_error
from .verdict import Verdict, VerdictBands, judge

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


# the targets, offsets and tumbles the identification is held to (docs/design.md,
# "Identification"), each from recommended/case1 with the realistic sensor
IDENTIFICATION = (
    EnvelopeRow("target 10 kg", sim=_target(10.0)),
    EnvelopeRow("target 140 kg (Table I)"),
    EnvelopeRow("target 2000 kg", sim=_target(2000.0)),
    EnvelopeRow("offset (1.5, 0, 0.5) m", sim={"target.grasp_offset": [1.5, 0.0, 0.5]}),
    EnvelopeRow("offset (0, 1.5, 0.5) m", sim={"target.grasp_offset": [0.0, 1.5, 0.5]}),
    EnvelopeRow("offset (0, 0, 1.5) m", sim={"target.grasp_offset": [0.0, 0.0, 1.5]}),
    EnvelopeRow("tumble about world x", both=_axis(1, 0, 0)),
    EnvelopeRow("tumble about world y", both=_axis(0, 1, 0)),
    EnvelopeRow("tumble about (1, 1, 1)", both=_axis(1, 1, 1)),
    EnvelopeRow(
        "tumble about world z, planner.duration auto",
        both=_axis(0, 0, 1),
        controller={"planner.duration": 0.0},
    ),
)


# the paper's cases with each sensor profile (the results table of docs/results.md)
CASES = tuple(
    EnvelopeRow(f"{family}/{case}, {sensor} sensor", family=family, case=case, sensor=sensor)
    for family in ("recommended", "paper")
    for case in ("case1", "case2", "impact")
    for sensor in ("ideal", "realistic")
)


#: the controls a row can run under, each (sim, controller) overrides: ``dead``, the wrist
#: reads its tare value (nothing of the load reaches the controller); ``frozen``, the
#: estimate stays the prior; ``ideal``, the paper's exact sensor instead of the row's
CONTROLS = {
    "live": ({}, {}),
    "dead": ({"sensor.dead": True}, {}),
    "frozen": ({}, {"estimator.frozen": True}),
    "ideal": ({}, {}),
}


@dataclass
class EnvelopeResult:
    """A row's outcome: refused by the planner (``refusal``) or run (``verdict``, and the
    stability report's verdict at the contact configuration, ``report_stable``), with the
    identified body against the truth and the RMS impedance residual over the verdict's
    window (``ClosedLoopResult.residual``)."""

    row: EnvelopeRow
    refusal: str | None = None
    verdict: Verdict | None = None
    plan_duration: float | None = None
    report_stable: bool | None = None
    seed: int | None = None
    control: str = "live"
    identification: IdentificationError | None = None
    residual_rms: float | None = None

    @property
    def outcome(self) -> str:
        if self.refusal is not None:
            return "refused"
        outcome = self.verdict.outcome
        return "NOT converged" if outcome == "not converged" else outcome


def scenario_for(row: EnvelopeRow, seed: int | None = None, control: str = "live") -> Scenario:
    """The row's scenario, with the sensor noise of ``seed`` (None: the profile's) under
    ``control`` (:data:`CONTROLS`); raises ParameterError when the planner refuses it."""
    if control not in CONTROLS:
        raise ValueError(f"control = {control!r}: must be one of {list(CONTROLS)}")
    sim_control, controller_control = CONTROLS[control]
    controller = {**row.both, **row.controller, **controller_control}
    if row.controller_urdf_factor != 1.0:
        controller["urdf_path"] = scaled_urdf(row.controller_urdf_factor)
    sim = {**row.both, **row.sim, **sim_control}
    if seed is not None:
        sim["sensor.seed"] = seed
    sensor = "ideal" if control == "ideal" else row.sensor
    return Scenario.from_files(scenario_files(row.family, row.case, sensor), controller, sim)


def run_row(
    row: EnvelopeRow, duration: float = 35.0, seed: int | None = None, control: str = "live"
) -> EnvelopeResult:
    """The row run for ``duration`` seconds after the contact and judged."""
    try:
        scenario = scenario_for(row, seed, control)
    except PlanRefused as error:  # any other parameter error is a bug of the row: raised
        return EnvelopeResult(row, refusal=str(error), seed=seed, control=control)
    report = scenario.stability()
    result = scenario.run(duration)
    bands = VerdictBands()
    verdict = judge(
        result, scenario.sim.robot.velocity_limit, duration, bands, scenario.plan.duration
    )
    tail = result.time >= result.time[-1] - bands.window
    identified = None
    if scenario.controller.estimator is not None and not result.diverged:
        identified = identification_error(
            result.estimate[-1], result.estimate_covariance, scenario.sim.target.inertia_in_ee()
        )
    return EnvelopeResult(
        row,
        verdict=verdict,
        plan_duration=scenario.plan.duration,
        report_stable=report.stable,
        seed=seed,
        control=control,
        identification=identified,
        residual_rms=float(np.sqrt(np.mean(np.sum(result.residual[tail] ** 2, axis=1)))),
    )
