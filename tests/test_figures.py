"""Every figure kind renders in PDF and SVG (synthetic runs: milliseconds, no simulation), and
the headings figure carries what an engineer reads off it."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from tests.conftest import shipped_study
from wdr_control.output.figures import FORMATS, FigureSet, check_format
from wdr_control.output.heading_plots import headings_figure, past_setpoint_deg
from wdr_control.output.plots import plot_study
from wdr_control.output.sweep_plots import _label, plot_sweep, step_bins
from wdr_control.output.validation_plots import plot_validation
from wdr_control.simulation import SimResult
from wdr_control.validation import Check


def _run(name, target, overshoot_deg, t_end=200.0, solver=False, seed=0):
    """A synthetic run: the target heading rises from 0 to a 30-deg set point and overshoots."""
    t = np.arange(0.0, t_end, 0.1)
    sp = np.full_like(t, 30.0)
    psi = 30.0 * (1 - np.exp(-t / 5.0)) + overshoot_deg * np.exp(-(((t - 40.0) / 6.0) ** 2))
    rng = np.random.default_rng(seed)
    cols = {
        "t_s": t, "psi_float_deg": psi, "psi_glider_deg": psi - 8.0, "r_float_deg_s": np.gradient(psi, t),
        "r_glider_deg_s": np.gradient(psi, t), "rudder_deg": np.clip(30.0 - psi, -30, 30), "setpoint_deg": sp,
        "theta_deg": 4 + np.sin(t), "phi_deg": 0.3 * np.sin(t), "north_m": 0.3 * t, "east_m": 0.1 * t,
    }  # fmt: skip
    if solver:
        cols["solve_ms"] = 3.0 + rng.uniform(0, 5, len(t))
        cols["current_north_est_mps"] = np.full_like(t, 0.09)
        cols["current_east_est_mps"] = np.zeros_like(t)
        cols["current_north_true_mps"] = np.full_like(t, 0.1)
        cols["current_east_true_mps"] = np.zeros_like(t)
    return SimResult(name, target, cols, None, 0.0, change_times=(0.0,))


def _metrics(results):
    return {"controllers": {r.controller: {r.target: {"settling_time_s": 40.0, "iae_deg_s": 100.0}} for r in results}}


@pytest.fixture(scope="module")
def study():
    return shipped_study("default")


@pytest.mark.parametrize("fmt", ["pdf", "svg"])
def test_every_study_figure_renders_as_vector(tmp_path, study, fmt):
    results = [_run("small", "float", 0.6), _run("big", "float", 16.0, solver=True)]
    figs = plot_study(results, tmp_path, "t", study, _metrics(results), {"big": 0.5}, fmt, embed=True)
    names = {p.name for p in figs.paths}
    assert names == {
        f"{n}.{fmt}" for n in ("headings", "rudder_yaw_rates", "umbilical", "track", "solve_time", "current_estimate")
    }
    for p in figs.paths:
        _assert_vector(p, fmt)
    assert all(s.uri.startswith("data:image/") for s in figs.saved)  # kept for the report


def _assert_vector(path, fmt):
    data = path.read_bytes()
    if fmt == "pdf":
        assert data.startswith(b"%PDF") and b"CreationDate" not in data
    else:
        root = ET.fromstring(data)
        assert root.tag.endswith("svg") and len(root) > 0


@pytest.mark.parametrize("fmt", ["pdf", "svg"])
def test_sweep_and_validation_figures_render_as_vector(tmp_path, study, fmt):
    rows = []
    for i, (h, step) in enumerate([(0.1, 30), (0.2, 30), (0.3, 180), (0.25, 180)]):
        for name in ("a", "b"):
            rows.append({
                "scenario": i, "controller": name, "waves.height_m": h, "setpoint.heading_deg": step,
                "pass": name == "a" and step == 30, "lost_control": name == "b" and step == 180,
                "target": "float", "float.iae_deg_s": 100.0 * (1 + i),
            })  # fmt: skip
    spec = type("Spec", (), {"name": "s"})()
    figs = plot_sweep(rows, spec, ["a", "b"], ["waves.height_m", "setpoint.heading_deg"], tmp_path, fmt,
                      steps={0: 30.0, 1: 30.0, 2: 180.0, 3: 180.0})  # fmt: skip
    assert {p.name for p in figs.paths} == {f"{n}.{fmt}" for n in ("pass_fail", "pass_by_setpoint", "iae")}
    checks = [Check("longitudinal.mean_speed_float_mps", "0.3", 0.29, "0.30 +- 0.03", True, lo=0.27, hi=0.33)]
    lon = _run("lon", None, 0.0)
    t = lon.columns["t_s"]
    speed = np.full_like(t, 0.3)
    lon.columns.update(heave_float_m=0.1 * np.sin(t), float_north_m=0.3 * t, u_float_mps=speed, u_glider_mps=speed)
    vfigs = plot_validation(tmp_path / "v", lon, study, _run("ste", None, 0.0), [_run("p", "float", 3.0)], checks, fmt)
    assert len(vfigs.paths) == 3
    for p in figs.paths + vfigs.paths:
        _assert_vector(p, fmt)


def test_headings_show_band_bound_settling_and_a_zoom_that_separates_small_and_large_overshoots(study):
    results = [_run("small", "float", 0.6), _run("big", "float", 16.0)]
    fig = headings_figure(results, "t", study.criteria, _metrics(results))
    main, zoom = fig.axes[:2]
    labels = main.get_legend_handles_labels()[1]
    assert "set point" in labels and any("settling band" in s for s in labels)
    assert any(f"overshoot bound {study.criteria.overshoot_deg:g}" in s for s in labels)
    assert sum("settled 40 s" in t.get_text() for t in main.texts) == 2  # each controller's settling time
    sp_line = next(ln for ln in main.get_lines() if ln.get_label() == "set point")
    assert sp_line.get_zorder() > max(ln.get_zorder() for ln in main.get_lines() if ":" in ln.get_label())
    lo, hi = zoom.get_ylim()
    assert hi == pytest.approx(5.0) and lo == pytest.approx(-5.0)
    # the legend sits outside the axes (it covers no data)
    leg = main.get_legend()
    assert leg.get_bbox_to_anchor().transformed(main.transAxes.inverted()).x0 > 1.0
    # in the zoom, the 0.6-deg overshoot peaks inside the panel, the 16-deg one leaves it
    peaks = [float(np.max(past_setpoint_deg(r))) for r in results]
    assert 0.3 < peaks[0] < hi < peaks[1]


def test_format_is_checked_and_axis_labels_are_words_with_one_unit(tmp_path):
    assert FORMATS[0] == "png"
    with pytest.raises(ValueError, match="png, pdf, svg"):
        check_format("jpg")
    with pytest.raises(ValueError):
        FigureSet(tmp_path, "eps")
    assert _label("waves.height_m") == "wave height (m)"
    assert _label("sensors.yaw_rate_std_deg_s") == "gyro noise std (deg/s)"
    assert _label("plant.scale.rudder.lift_slope_per_rad") == "plant rudder lift slope (x nominal)"
    assert _label("setpoint.heading_deg").count("(") == 1


def test_step_bins_keep_30_and_180_deg_steps_apart():
    assert [lab for lab, _ in step_bins({0: 30.0, 1: 180.0, 2: 30.2})] == ["30°", "180°"]
    many = {i: float(v) for i, v in enumerate(np.linspace(0, 180, 20))}
    bins = step_bins(many)
    assert len(bins) == 6 and sum(len(m) for _, m in bins) == 20


def test_rudder_limit_comes_from_the_model(tmp_path, study):
    figs = plot_study([_run("a", "float", 1.0)], tmp_path, "t", study, None, None, "svg")
    assert figs.paths
    lim = math.degrees(study.plant_model.rudder_max)
    from wdr_control.output.plots import _rudder_figure

    fig = _rudder_figure([_run("a", "float", 1.0)], ["C0"], "t", study)
    ys = {round(float(ln.get_ydata()[0]), 6) for ln in fig.axes[0].get_lines() if ln.get_linestyle() == "--"}
    assert ys == {round(lim, 6), round(-lim, 6)}
