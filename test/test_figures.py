"""Figs. 4–7: what each panel draws, and what the figures say about the runs."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from space_robot_impedance.params.resources import config_path
from space_robot_impedance.study.loop.verdict import VerdictBands, run_events
from space_robot_impedance.study.pictures.figures import (
    NOTES_GID,
    STYLES,
    NominalNote,
    _base_rows,
    coincide,
    nominal_figure,
    plot_figures,
    velocity_figure,
)
from space_robot_impedance.study.runs.bag_analysis import RunData

T = np.linspace(0.0, 20.0, 201)


def _run(scale: float = 1.0, status: dict | None = None) -> RunData:
    """A run whose twist lags the desired one by a decaying error; identity poses shifted."""
    desired = np.column_stack([np.cos(T + k) * 0.05 for k in range(6)])
    error = scale * 1e-3 * np.exp(-T)[:, None] * np.arange(1, 7)
    pose_desired = np.tile([0.1, 0.2, 0.3, 0.0, 0.0, 0.0, 1.0], (len(T), 1))
    pose = pose_desired.copy()
    pose[:, 0] += scale * 2e-3 * np.exp(-T)
    wrench = np.column_stack([np.sin(T * (k + 1)) for k in range(6)]) * scale
    run = RunData(path="synthetic", status=dict(status or {}))
    for name, rows in {
        "twist_desired": desired,
        "twist": desired + error,
        "pose_desired": pose_desired,
        "pose": pose,
        "wrench": wrench,
        "nominal_wrench": wrench * 0.5,
    }.items():
        run.time[name], run.data[name] = T, rows
    return run


def _note(fig):
    (note,) = [text for text in fig.texts if text.get_gid() == NOTES_GID]
    return note


def _ax_lines(fig, row: int, col: int):
    return fig.axes[3 * row + col].get_lines()


def test_the_error_panel_is_actual_minus_desired_on_a_log_scale():
    run = _run()
    fig = velocity_figure({"case1": run}, ("case1",), "Fig. 4")
    expected = (
        np.linalg.norm((run.data["twist"] - run.data["twist_desired"])[:, :3], axis=1),
        np.linalg.norm((run.data["twist"] - run.data["twist_desired"])[:, 3:], axis=1),
        2e-3 * np.exp(-T),
    )
    bands = VerdictBands()
    tail = T >= T[-1] - bands.window  # the verdict's window: the last 10 s
    for col, (values, band) in enumerate(
        zip(expected, (bands.twist_linear, bands.twist_angular, bands.pose_linear), strict=True)
    ):
        ax = fig.axes[6 + col]
        assert ax.get_yscale() == "log"
        case, judged, band_line = ax.get_lines()
        np.testing.assert_allclose(case.get_ydata(), values, rtol=1e-12, atol=1e-15)
        assert np.all(values > 0)  # an exact zero would be left out (nan) on the log scale
        # the run's judged value over the window: the RMS of a twist error, the largest pose one
        value = np.sqrt(np.mean(values[tail] ** 2)) if col < 2 else values[tail].max()
        assert judged.get_ydata() == pytest.approx([value, value], rel=1e-12)
        assert list(band_line.get_ydata()) == [band, band]
        assert list(band_line.get_xdata()) == list(judged.get_xdata()) == [10.0, 20.0]
        (shade,) = ax.patches  # the window, shaded
        assert shade.get_label() == "verdict window (10 s)"
        assert shade.get_extents().width > 0
    assert "as the controller measured it" in fig.axes[6].get_ylabel()
    assert "as the controller measured it" in fig.axes[0].get_ylabel()


def test_the_velocity_caption_states_every_criterion_of_the_verdict():
    bands = VerdictBands(window=5.0, twist_linear=2e-3)
    fig = velocity_figure({"case1": _run()}, ("case1",), "Fig. 4", bands=bands)
    caption = _note(fig).get_text()
    for said in (
        "over the last 5 s",
        "‖v − v_d‖ ≤ 0.002 m/s",
        f"‖ω − ω_d‖ ≤ {bands.twist_angular:g} rad/s",
        f"‖p − p_d‖ ≤ {bands.pose_linear:g} m",
        f"rotation error ≤ {bands.pose_angular:g} rad",
        "no joint stop, speed-limit event, saturated command or damped step",
        f"σ_min/σ_max ≥ {bands.sigma_ratio_margin:g}",
        f"momentum drift ≤ {bands.momentum_drift:g}",
    ):
        assert said in caption, (said, caption)
    assert list(fig.axes[6].get_lines()[-1].get_xdata()) == [15.0, 20.0]


def test_one_colour_and_style_per_case_in_every_figure():
    """Case 2 keeps its colour and dotted line when case 1 is missing, in Fig. 4 and 6."""
    runs = {"case2": _run(2.0)}
    figs = (
        velocity_figure(runs, ("case1", "case2"), "Fig. 4"),
        nominal_figure(runs, "wrench", "nominal_wrench", ("f", "n"), list("abcdef"), "Fig. 6"),
    )
    for fig in figs:
        by_label = {line.get_label().split(" (")[0]: line for line in _ax_lines(fig, 0, 0)}
        case2 = by_label["case"]  # "case (2)" split at " ("
        assert case2.get_color() == STYLES["case2"]["color"]
        assert case2.get_linestyle() == ":"
    assert _ax_lines(figs[0], 0, 0)[0].get_linestyle() == "-"  # desired is solid


def test_coinciding_cases_say_so_in_the_legend():
    same = velocity_figure({"case1": _run(), "case2": _run()}, ("case1", "case2"), "Fig. 4")
    labels = [line.get_label() for line in _ax_lines(same, 0, 0)]
    assert labels[2] == "case (2) (coincides with case (1) within 1%)", labels
    apart = velocity_figure({"case1": _run(), "case2": _run(40.0)}, ("case1", "case2"), "x")
    assert [line.get_label() for line in _ax_lines(apart, 0, 0)][2] == "case (2)"


def test_coincide_is_relative_to_the_series_and_needs_overlap():
    a = np.column_stack([np.sin(T), 100 * np.cos(T)])
    assert coincide(T, a, T, a * (1 + 0.005))
    assert not coincide(T, a, T, a * (1 + 0.02))
    shifted = a.copy()
    shifted[:, 0] += 0.05  # 5 % of column 0's scale, though tiny against column 1
    assert not coincide(T, a, T, shifted)
    assert not coincide(T, a, T + 100.0, a)


def test_an_unclean_run_is_named_under_its_figure_with_its_counts():
    clean, dirty = _run(), _run(status={"stop_contacts": 12, "saturated_commands": 3})
    verdicts = {"case1": {"converged": True}, "case2": {"converged": False, "damped_steps": 4}}
    fig = velocity_figure(
        {"case1": clean, "case2": dirty}, ("case1", "case2"), "Fig. 4", verdicts=verdicts
    )
    note = _note(fig)
    assert note.get_text().splitlines()[:2] == [
        "case (1): converged",
        "case (2): NOT converged; unclean: 3 saturated commands, 12 stop contacts, 4 damped steps",
    ]
    assert note.get_color() == "tab:red"
    quiet = velocity_figure({"case1": clean}, ("case1",), "Fig. 4")
    assert _note(quiet).get_text().splitlines()[0] == "case (1): clean"
    assert _note(quiet).get_color() == "0.2"


def test_run_events_names_every_counter_that_is_not_zero():
    assert run_events({"timeouts": 0, "late_answers": 0}) == []
    assert run_events({"repeated_states": 1}) == []  # state 0 offered again: the same run
    assert run_events(
        {"timeouts": 2, "speed_limit_events": 1, "diverged": True},
        {"damped_steps": 0, "diverged": True, "why_diverged": "momentum drift 0.5"},
    ) == ["2 timeouts", "1 speed limit events", "diverged (momentum drift 0.5)"]


def test_the_nominal_caption_names_the_estimate_and_the_plan():
    note = NominalNote(estimated_mass=50.0, plan_duration=20.0)
    fig = nominal_figure(
        {"case1": _run()}, "wrench", "nominal_wrench", ("f", "n"), list("abcdef"), "x", note=note
    )
    text = _note(fig).get_text()
    assert "estimated target (50 kg" in text and "(t = 20 s)" in text
    assert _ax_lines(fig, 0, 0)[0].get_label() == "nominal (planner)"


def test_base_orientation_is_roll_pitch_yaw_unwrapped():
    """R = Rz(yaw) Ry(pitch) Rx(roll); a yaw turning through pi stays continuous."""
    yaw = np.linspace(0.0, 5.0, 60)
    rows = []
    for y in yaw:
        R = pin.rpy.rpyToMatrix(0.1, -0.2, y)
        rows.append(np.r_[1.0, 2.0, 3.0, pin.Quaternion(R).coeffs()])
    out = _base_rows(np.array(rows))
    np.testing.assert_allclose(out[:, 3], 0.1, atol=1e-12)
    np.testing.assert_allclose(out[:, 4], -0.2, atol=1e-12)
    np.testing.assert_allclose(out[:, 5], yaw, atol=1e-12)


@pytest.mark.parametrize("cases", [("case1", "case2", "impact"), ("impact",)])
def test_plot_figures_writes_the_figures_of_the_runs_present(tmp_path, cases):
    runs = {case: _run() for case in cases}
    written = plot_figures(runs, str(tmp_path), "recommended")
    names = sorted(p.split("/")[-1] for p in written)
    expected = ["fig7_impact_velocity.png"]
    if "case1" in cases:
        expected = ["fig4_ee_velocity.png", "fig6_internal_wrench.png", *expected]
    assert names == expected  # no base series: no Fig. 5
    assert all((tmp_path / name).stat().st_size > 10_000 for name in names)


def test_the_identification_figure_draws_the_estimate_its_band_and_the_truth():
    """Fig. 8: each panel the estimate of a run (mass, centre of mass, inertia about the ee
    origin) as steps, a 3-sigma band whose half-width is 3 sigma of that quantity (the mass:
    3 sqrt(P_00)), and the truth as a line."""
    from space_robot_impedance.core.model import TargetParams
    from space_robot_impedance.study.pictures.figures import IDENTIFIED, identification_figure

    truth = TargetParams(140.0, (18.0, 20.0, 22.0), (0.0, 0.0, 0.5)).inertia_in_ee()
    prior = TargetParams(50.0, (10.0, 10.0, 10.0), (0.0, 0.0, 0.5)).inertia_in_ee()
    pi = np.vstack([prior.toDynamicParameters(), truth.toDynamicParameters()])
    covariance = np.stack([np.eye(10) * 4.0, np.eye(10) * 0.25]).reshape(2, 100)
    run = RunData(path="synthetic")
    run.time["estimate"], run.data["estimate"] = np.array([0.0, 3.0]), pi
    run.time["estimate_covariance"], run.data["estimate_covariance"] = (
        run.time["estimate"],
        covariance,
    )
    assert identification_figure({"case1": _run()}, "none") is None  # nothing recorded
    fig = identification_figure({"case1": run}, "Fig. 8", truth)
    assert len(IDENTIFIED) == 6
    mass_axis = fig.axes[0]
    (estimate, true) = mass_axis.get_lines()
    np.testing.assert_allclose(estimate.get_ydata(), [50.0, 140.0])
    np.testing.assert_allclose(true.get_ydata(), [140.0, 140.0])
    (band,) = mass_axis.collections
    heights = np.ptp(band.get_paths()[0].vertices[:, 1])
    assert heights == pytest.approx(140.0 + 3 * 0.5 - (50.0 - 3 * 2.0), rel=1e-6)
    izz = fig.axes[5].get_lines()
    np.testing.assert_allclose(izz[1].get_ydata()[0], truth.toDynamicParameters()[9])


def test_no_tool_replaces_a_file_it_did_not_write(tmp_path, capsys):
    """render and plot_figures replace an earlier output only with --overwrite, and even then
    only a file of the kind they write (its first bytes, not its name); sweep --overwrite
    only a results file a sweep wrote. Each refusal exits 2 naming the file, which is kept."""
    from space_robot_impedance.tools import plot_figures, render, sweep
    from space_robot_impedance.tools.cli import refusal_to_replace

    notes = tmp_path / "fig4_ee_velocity.png"
    notes.write_text("my notes, named like a figure")
    gif = tmp_path / "capture.gif"
    gif.write_text("not a GIF")
    bag = str(tmp_path / "no_bag")
    cases = [
        (plot_figures.main, ["--case1", bag, "--out", str(tmp_path)], "holds figures already"),
        (
            plot_figures.main,
            ["--case1", bag, "--out", str(tmp_path), "--overwrite"],
            "it is no PNG file",
        ),
        (plot_figures.main, ["--case1", bag, "--out", str(gif)], "is a file"),
        (render.main, [bag, "--out", str(gif)], "exists: give --overwrite"),
        (render.main, [bag, "--out", str(gif), "--overwrite"], "it is no GIF file"),
    ]
    for tool, args, shown in cases:
        with pytest.raises(SystemExit) as stop:
            tool(args)
        assert stop.value.code == 2 and shown in capsys.readouterr().err, (args, shown)
    assert notes.read_text() == "my notes, named like a figure" and gif.read_text() == "not a GIF"
    results = tmp_path / "sweep" / "results.csv"
    results.parent.mkdir()
    results.write_text("name,grade\nada,1\n")
    sweep_file = config_path("sweeps/monte_carlo.yaml")
    assert sweep.main([sweep_file, "--out", str(results.parent), "--overwrite"]) == 2
    assert "it is no sweep's results file" in capsys.readouterr().err
    assert results.read_text() == "name,grade\nada,1\n"
    png = tmp_path / "real.png"
    png.write_bytes(b"\x89PNG\r\n\x1a\n" + bytes(8))
    assert refusal_to_replace(png) is None and "it is a folder" in refusal_to_replace(tmp_path)
