"""Sweeps (``study/sweep/``, the ``sweep`` tool): a sweep file is checked before anything
runs; its points are the grid x the draws, reproducible from the seed; the rows a 2-worker
Dask LocalCluster writes equal the serial ones, with a worker killed mid-point; a resumed
sweep runs only what is missing; a failing point is recorded, not fatal."""

from __future__ import annotations

import functools
import os
from pathlib import Path

import cloudpickle
import numpy as np
import pytest
from helpers import cached_scenario

from space_robot_impedance.params.scenarios import scenario_files
from space_robot_impedance.study.loop.verdict import CRITERION_NAMES, judge
from space_robot_impedance.study.sweep.client import run_sweep
from space_robot_impedance.study.sweep.points import point_columns, run_point
from space_robot_impedance.study.sweep.results import ResultsFile, read_results, summary_table
from space_robot_impedance.study.sweep.spec import OUTCOMES, SweepError, load_sweep
from space_robot_impedance.tools.sweep import main as sweep_main

# the worker-killing run below travels to the workers by value (they need not import tests)
cloudpickle.register_pickle_by_value(__import__(__name__))

SMALL = """
sweep:
  name: small
  duration: 1.0
  seed: 5
  verdict: {window: 0.5}
  grid:
    factors:
      target.mass: {values: [20, 140.0, 1000.0], scale_with: [target.inertia]}
      target.grasp_offset[2]: [0.3, 0.6]
"""


def _file(tmp_path: Path, text: str, name: str = "sweep.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def _refused(tmp_path: Path, body: str) -> str:
    with pytest.raises(SweepError) as error:
        load_sweep(_file(tmp_path, "sweep:\n  duration: 1.0\n" + body)).points()
    return str(error.value)


def _without_wall_time(rows):
    return [{k: v for k, v in row.items() if k != "wall_time"} for row in rows]


# --- the sweep file -----------------------------------------------------------------


def test_a_bad_factor_is_refused_before_anything_runs_naming_it(tmp_path):
    message = _refused(tmp_path, "  grid:\n    factors:\n      target.mas: [1.0]\n")
    assert "unknown parameter 'target.mas'" in message and "did you mean 'target.mass'" in message
    # a value the simulator's table refuses, named with the point and the parameter
    message = _refused(tmp_path, "  grid:\n    factors:\n      target.mass: [10.0, -3.0]\n")
    assert "point 1" in message and "'target.mass' = -3.0" in message and "must be > 0" in message
    message = _refused(tmp_path, "  grid:\n    factors:\n      family: [paper, papr]\n")
    assert "family = 'papr'" in message
    message = _refused(
        tmp_path,
        "  monte_carlo:\n    samples: 2\n    factors:\n"
        "      target.mass: {distribution: direction}\n",
    )
    assert "'direction'" in message and "target.mass" in message
    message = _refused(
        tmp_path,
        "  monte_carlo:\n    samples: 2\n    factors:\n"
        "      target.mass: {distribution: log_uniform, low: 0.0, high: 3.0}\n",
    )
    assert "low = 0.0" in message
    message = _refused(tmp_path, "  grid:\n    factors:\n      target.inertia[3]: [1.0]\n")
    assert "has 3 elements" in message
    message = _refused(tmp_path, "  grid:\n    factors:\n      nobody/control_period: [0.001]\n")
    assert "unknown node 'nobody'" in message
    message = _refused(
        tmp_path, "  grid:\n    factors:\n      target.mass: {values: [1.0], sacle: 2}\n"
    )
    assert "unknown field 'sacle'" in message
    message = _refused(
        tmp_path, "  grid:\n    factors:\n      target.mass: {linspace: [1.0, 2.0]}\n"
    )
    assert "[start, stop, count]" in message


def test_grid_points_route_scale_and_cross(tmp_path):
    spec = load_sweep(_file(tmp_path, SMALL))
    points = spec.points()
    assert len(points) == 6
    assert [dict(p.assignment)["target.mass"] for p in points] == [
        20,
        20,
        140.0,
        140.0,
        1000.0,
        1000.0,
    ]
    for point in points:
        mass = point.sim["target.mass"]
        assert isinstance(mass, float)  # a YAML 20 is meant as a mass of 20.0 kg
        # Table I's shape kept: inertia / mass as in the base (140 kg, 18, 20, 22)
        np.testing.assert_allclose(
            np.array(point.sim["target.inertia"]) / mass, np.array([18, 20, 22]) / 140
        )
        assert point.sim["target.grasp_offset"][:2] == [0.0, 0.0]
        assert point.controller == {}  # the true target is the simulator's only
        assert point.seed == points[0].seed  # one draw: the same noise for every grid point
    assert len({p.key for p in points}) == 6
    one = load_sweep(
        _file(tmp_path, SMALL.replace("factors:", "mode: one_at_a_time\n    factors:"))
    )
    assert len(one.points()) == 3 + 2


def test_common_parameters_go_to_both_nodes_unless_a_node_is_named(tmp_path):
    spec = load_sweep(
        _file(
            tmp_path,
            "sweep:\n  grid:\n    factors:\n      grasp.tumble_rate: [0.02]\n"
            "      impedance_controller/planner.duration: [25.0]\n",
        )
    )
    (point,) = spec.points()
    assert point.sim["grasp.tumble_rate"] == point.controller["grasp.tumble_rate"] == 0.02
    assert point.controller["planner.duration"] == 25.0 and "planner.duration" not in point.sim


def test_monte_carlo_draws_are_reproducible_bounded_and_per_sample_seeded(tmp_path):
    text = """
sweep:
  seed: 11
  grid:
    factors:
      family: [paper, recommended]
  monte_carlo:
    samples: 50
    factors:
      target.mass: {distribution: log_uniform, low: 10.0, high: 2000.0}
      target.inertia: {distribution: uniform, low: 0.5, high: 2.0, scale: true}
      target.grasp_offset: {distribution: direction}
      grasp.tumble_rate: {distribution: normal, mean: 0.03, std: 0.01}
"""
    points = load_sweep(_file(tmp_path, text)).points()
    again = load_sweep(_file(tmp_path, text, "again.yaml")).points()
    other = load_sweep(
        _file(tmp_path, text.replace("seed: 11", "seed: 12"), "other.yaml")
    ).points()
    assert len(points) == 100
    assert [p.key for p in points] == [p.key for p in again]
    assert [p.sim for p in points] != [p.sim for p in other]
    masses = np.array([p.sim["target.mass"] for p in points[::2]])
    assert masses.min() >= 10.0 and masses.max() <= 2000.0
    assert np.median(masses) < 300  # log-uniform: the median is near sqrt(10 * 2000) = 141
    for point in points:
        assert np.linalg.norm(point.sim["target.grasp_offset"]) == pytest.approx(
            0.5
        )  # base length
        scale = dict(point.assignment)["target.inertia"]
        np.testing.assert_allclose(
            point.sim["target.inertia"], np.multiply([18.0, 20.0, 22.0], scale)
        )
    # the two laws of one sample share its target and noise; samples differ
    assert all(
        a.sim == b.sim and a.seed == b.seed for a, b in zip(points[::2], points[1::2], strict=True)
    )
    assert len({p.seed for p in points}) == 50


# --- running it -----------------------------------------------------------------------


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    """The small sweep run serially once: (spec, rows, directory)."""
    directory = tmp_path_factory.mktemp("sweep")
    spec = load_sweep(_file(directory, SMALL))
    run = run_sweep(spec, directory / "results.csv", serial=True, progress=False)
    return spec, run.rows, directory


def test_a_serial_sweep_writes_one_complete_row_per_point(small):
    spec, rows, directory = small
    assert [r["point"] for r in rows] == list(range(6))
    assert rows == read_results(directory / "results.csv")  # the file holds exactly these
    for row in rows:
        # 1 s of a 20 s plan: every criterion is measured, and none makes it converged
        assert row["outcome"] == "too short" and not row["converged"], row["why"]
        assert all(isinstance(row[name], float) for name in CRITERION_NAMES)
        assert row["wall_time"] > 0 and row["plan_duration"] == 20.0
        assert row["why"] == "1 s run < the plan's 20 s + the 0.5 s window"
    # a row is the verdict of the same scenario built and judged by hand
    row = rows[4]
    sim = {
        "target.mass": 1000.0,
        "target.inertia": [18.0 * 1000 / 140, 20.0 * 1000 / 140, 22.0 * 1000 / 140],
        "target.grasp_offset": [0.0, 0.0, 0.3],
        "sensor.seed": row["seed"],
    }
    scenario = cached_scenario(scenario_files("recommended", "case1", "realistic"), {}, sim)
    verdict = judge(
        scenario.run(1.0),
        scenario.sim.robot.velocity_limit,
        1.0,
        spec.bands,
        scenario.plan.duration,
    )
    assert (row["target.mass"], row["target.grasp_offset[2]"]) == (1000.0, 0.3)
    assert {c.name: c.value for c in verdict.criteria} == {n: row[n] for n in CRITERION_NAMES}
    assert row["converged"] == verdict.converged


def _dies_once(point, factors, sentinel: str):
    """The real run, but the first worker to reach point 2 dies in the middle of it."""
    if point.index == 2 and not os.path.exists(sentinel):
        Path(sentinel).touch()
        os._exit(1)
    return run_point(point, factors)


@pytest.mark.timeout(600)
def test_a_local_cluster_with_a_lost_worker_gives_the_serial_rows(small, tmp_path):
    spec, rows, _ = small
    sentinel = tmp_path / "died"
    run = run_sweep(
        spec,
        tmp_path / "results.csv",
        workers=2,
        progress=False,
        run=functools.partial(_dies_once, sentinel=str(sentinel)),
    )
    assert sentinel.exists()  # a worker did die mid-point
    lines = (tmp_path / "results.csv").read_text().splitlines()
    assert len(lines) == 1 + 6  # none lost, none written twice
    assert _without_wall_time(run.rows) == _without_wall_time(rows)
    assert _without_wall_time(read_results(tmp_path / "results.csv")) == _without_wall_time(rows)


@pytest.mark.timeout(600)
def test_a_scheduler_address_runs_the_points_on_that_cluster(small, tmp_path):
    """--scheduler tcp://...: a cluster that is already there (here a one-worker
    LocalCluster started apart) runs them; the rows are the serial ones."""
    from dask.distributed import LocalCluster

    spec, rows, _ = small
    with LocalCluster(n_workers=1, threads_per_worker=1, dashboard_address=":0") as cluster:
        run = run_sweep(
            spec,
            tmp_path / "results.csv",
            scheduler=cluster.scheduler_address,
            limit=2,
            progress=False,
        )
        assert len(cluster.scheduler.workers) == 1
    assert _without_wall_time(run.rows) == _without_wall_time(rows[:2])


def test_resume_runs_only_the_missing_points_and_a_cut_row_again(small, tmp_path):
    spec, rows, _ = small
    results = tmp_path / "results.csv"
    first = run_sweep(spec, results, serial=True, limit=3, progress=False)
    assert (first.ran, first.skipped) == (3, 0)
    # an interruption in the middle of writing point 2's row
    text = results.read_text()
    results.write_text(text[: text.rindex("\n", 0, len(text) - 1) + 40])
    calls = []

    def counted(point, factors):
        calls.append(point.index)
        return run_point(point, factors)

    second = run_sweep(spec, results, serial=True, resume=True, progress=False, run=counted)
    assert calls == [2, 3, 4, 5] and (second.ran, second.skipped) == (4, 2)
    assert _without_wall_time(read_results(results)) == _without_wall_time(rows)
    # nothing left: resuming again runs nothing
    assert run_sweep(spec, results, serial=True, resume=True, progress=False, run=counted).ran == 0
    assert calls == [2, 3, 4, 5]
    # another sweep's results are not mixed in
    other = load_sweep(_file(tmp_path, SMALL.replace("seed: 5", "seed: 6"), "other.yaml"))
    with pytest.raises(SweepError, match="other parameters"):
        run_sweep(other, results, serial=True, resume=True, progress=False)


def test_a_failing_point_is_recorded_and_the_sweep_goes_on(tmp_path):
    spec = load_sweep(
        _file(
            tmp_path,
            "sweep:\n  duration: 0.2\n  grid:\n    factors:\n"
            "      urdf_path: ['', /nonexistent/chaser.urdf]\n",
        )
    )
    run = run_sweep(spec, tmp_path / "results.csv", serial=True, progress=False)
    good, bad = run.rows
    assert good["outcome"] in ("converged", "not converged", "too short")
    assert bad["outcome"] == "error" and "/nonexistent/chaser.urdf" in bad["why"]
    assert read_results(tmp_path / "results.csv")[1]["why"] == bad["why"]

    def raises(point, factors):  # a run that raises outside run_point is recorded too
        raise RuntimeError(f"boom at {point.index}")

    run = run_sweep(spec, tmp_path / "again.csv", serial=True, progress=False, run=raises)
    assert [r["why"] for r in run.rows] == ["RuntimeError: boom at 0", "RuntimeError: boom at 1"]


def test_the_sweep_tool_writes_results_summary_and_figures(small, tmp_path, capsys):
    spec, rows, directory = small
    sweep_file = directory / "sweep.yaml"
    out = tmp_path / "out"
    out.mkdir()
    (out / "results.csv").write_text((directory / "results.csv").read_text())
    # everything done: --resume only summarizes and draws
    assert sweep_main([str(sweep_file), "--out", str(out), "--resume", "--no-progress"]) == 0
    printed = capsys.readouterr().out
    counts = [sum(r["outcome"] == outcome for r in rows) for outcome in OUTCOMES]
    assert f"| all (6) | {' | '.join(map(str, counts))} |" in printed
    for name in (
        "map_target.mass__target.grasp_offset_2_.png",
        "error_vs_target.mass.png",
        "summary.md",
    ):
        assert (out / name).stat().st_size > 1000 or name == "summary.md", name
    assert (out / "sweep.yaml").read_text() == sweep_file.read_text()
    # existing results are neither overwritten nor mixed without being asked
    assert sweep_main([str(sweep_file), "--out", str(out), "--no-progress"]) == 2
    assert "--resume" in capsys.readouterr().err
    # a bad factor: exit status 2 and its name, nothing written
    bad = _file(
        tmp_path, SMALL.replace("target.grasp_offset[2]", "target.grasp_ofset[2]"), "bad.yaml"
    )
    assert sweep_main([str(bad), "--out", str(tmp_path / "bad"), "--no-progress"]) == 2
    assert "target.grasp_ofset" in capsys.readouterr().err and not (tmp_path / "bad").exists()


def test_results_file_refuses_other_columns(small, tmp_path):
    spec, _, _ = small
    results = tmp_path / "results.csv"
    results.write_text("point,key\n0,abc\n")
    with pytest.raises(SweepError, match="columns"):
        ResultsFile(results, spec.columns).load(spec.points())


def test_the_summary_counts_outcomes_per_value_of_each_categorical_factor(tmp_path):
    spec = load_sweep(
        _file(
            tmp_path,
            "sweep:\n  grid:\n    factors:\n      family: [paper, recommended]\n"
            "  monte_carlo:\n    samples: 2\n    factors:\n"
            "      target.inertia: {distribution: uniform, low: 0.5, high: 2.0, scale: true}\n"
            "      grasp.tumble_axis: {distribution: direction}\n",
        )
    )
    points = spec.points()
    outcomes = ["converged", "not converged", "refused", "converged"]
    rows = [
        {**point_columns(p, spec.factors), "outcome": o, "wall_time": 1.0 + p.index}
        for p, o in zip(points, outcomes, strict=True)
    ]
    assert "target.inertia scale" in rows[0] and "grasp.tumble_axis[2]" in rows[0]
    table = summary_table(rows, spec)
    assert "| all (4) | 2 | 1 | 0 | 0 | 1 | 0 | 2.5 |" in table
    assert "| family = paper (2) | 1 | 0 | 0 | 0 | 1 | 0 | 2.0 |" in table
    assert "| family = recommended (2) | 1 | 1 | 0 | 0 | 0 | 0 | 3.0 |" in table
