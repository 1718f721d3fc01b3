"""``stability_report``: eigenvalues of the sampled closed loop for a set of parameter files.

    stability_report --scenario recommended/case1 [--sensor realistic|ideal]
    stability_report --params-file common.yaml recommended.yaml case1.yaml [-p NAME:=VALUE]
    stability_report --scenario recommended/case1 --along-plan
    stability_report --scenario recommended/case1 --sensor ideal -s sensor.delay_periods:=1

Linearizes plant + wrist sensor + controller over one control period at the contact
configuration at rest (docs/design.md, "Stability report") and prints every eigenvalue, the
spectral radius, the slowest time constant and the causal sensor's loop eigenvalues. Exit status 0
if stable, 1 if not, 2 for a bad parameter. ``--along-plan`` also prints the frozen-time
margins at points of the plan with the contact's momentum, for the true target and the corners
of an uncertainty set around the estimated one (information: frozen-time eigenvalues of this
time-varying loop are conservative, see docs/design.md; the exit status stays the rest one).
"""

from __future__ import annotations

import sys

import numpy as np
import yaml

from ..params.scenarios import SENSOR_PROFILES, parse_scenario, scenario_files
from ..params.schema import ParameterError
from ..study.loop.closed_loop import Scenario
from .cli import tool_parser


def _overrides(pairs: list[str]) -> dict:
    values = {}
    for pair in pairs:
        name, sep, text = pair.partition(":=")
        if not sep:
            raise ParameterError(f"{pair!r}: write name:=value")
        values[name] = yaml.safe_load(text)
    return values


def reading_path(scenario) -> str:
    """How the wrist reading reaches the torque, and so whether the sensor's filter and delay
    are in the loop this report linearizes."""
    settings = scenario.controller.settings
    if not settings.force_feedback:
        return "not used (no force feedback): the sensor is not in the loop"
    if not settings.wrench_prediction:
        return "fed back as read, every period: its filter and delay are states of this loop"
    bandwidth = scenario.controller.predictor.correction_bandwidth
    estimator = scenario.controller.estimator
    identified = (
        ""
        if estimator.frozen
        else "; it also feeds the identification, a parameter of this "
        f"loop held at its value (updated once every {estimator.window:g} s from all windows)"
    )
    if bandwidth > 0:
        return (
            f"corrects the predicted wrench through a {bandwidth:g} Hz low-pass every period: "
            f"its filter and delay are states of this loop{identified}"
        )
    return (
        "does not enter the torque within a period (wrench_correction_bandwidth 0): the "
        f"sensor's filter and delay do not move these eigenvalues{identified}"
    )


def main(argv: list[str] | None = None) -> int:
    parser = tool_parser("stability_report", __doc__)
    parser.add_argument("--scenario", help="family/case, e.g. recommended/case1")
    parser.add_argument(
        "--params-file",
        dest="params_files",
        action="extend",
        nargs="+",
        default=[],
        metavar="FILE",
        help="ROS parameter files, layered in order (after the scenario's, with --scenario)",
    )
    parser.add_argument(
        "-p",
        dest="overrides",
        action="append",
        default=[],
        help="controller parameter override name:=value",
    )
    parser.add_argument(
        "-s",
        dest="sim_overrides",
        action="append",
        default=[],
        help="simulator parameter override name:=value (e.g. the sensor's)",
    )
    parser.add_argument(
        "--sensor",
        choices=SENSOR_PROFILES,
        default="realistic",
        help="sensor profile layered last with --scenario (default: realistic)",
    )
    parser.add_argument(
        "--along-plan", action="store_true", help="also the frozen-time margins along the plan"
    )
    args = parser.parse_args(argv)
    if not (args.scenario or args.params_files):
        parser.error("give --scenario, --params-file, or both")
    try:
        files = [
            *(
                scenario_files(*parse_scenario(args.scenario), args.sensor)
                if args.scenario
                else []
            ),
            *args.params_files,
        ]
        scenario = Scenario.from_files(
            files, _overrides(args.overrides), _overrides(args.sim_overrides)
        )
    except (ParameterError, ValueError, OSError) as error:
        print(f"stability_report: {error}", file=sys.stderr)
        return 2
    report = scenario.stability()
    settings = scenario.controller.settings
    print(
        f"sampled closed loop at {report.control_period * 1e3:g} ms, task frame "
        f"{settings.task_frame}, "
        f"force feedback {settings.force_feedback}, wrench prediction "
        f"{settings.wrench_prediction}, "
        f"null-space damping {settings.nullspace_damping:g}"
    )
    print(report.table())
    print(
        f"\nspectral radius {report.spectral_radius:.9f}; neutral modes "
        f"{int(report.neutral.sum())}; "
        f"slowest decaying mode {report.slowest_time_constant:.4g} s; "
        f"{'STABLE' if report.stable else 'UNSTABLE'}"
    )
    print(f"the wrist reading: {reading_path(scenario)}")
    if report.sensor_loop_eigenvalues.size:
        print(
            f"causal-sensor loop (held torque and sensor stages at a fixed state): "
            f"spectral radius "
            f"{np.max(np.abs(report.sensor_loop_eigenvalues)):.6f}"
        )
    if args.along_plan:
        along = scenario.stability_along_plan()
        worst = along.worst()
        print("\n" + along.table())
        print(
            f"\nworst frozen-time point: {worst.target} at "
            f"{'rest' if worst.time is None else f't = {worst.time:g} s'}, "
            f"|lambda| = {worst.largest_modulus:.9f}"
        )
    return 0 if report.stable else 1


if __name__ == "__main__":
    sys.exit(main())
