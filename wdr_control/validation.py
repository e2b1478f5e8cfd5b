"""Paper-vs-model validation (Li et al. 2019, Sec. 4): runs the shipped studies/paper_*.toml
and compares each quantity with the paper (``quantity | paper | model | tolerance | ok``).

Tolerances are the project's acceptance bands (docs/model.md explains the pitch band: the
paper's 6 deg mean exceeds the static bound tan(theta) = D_float / W <= T / W = 4.2 deg).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .metrics import float_lag_s, result_metrics, wrap_deg
from .model import GRAVITY
from .settings import load_study, shipped_file
from .simulation import SimResult, simulate

TRANSIENT_S = 150.0


@dataclass
class Check:
    quantity: str
    paper: str
    model: float | None
    tolerance: str
    ok: bool
    #: "calibration" (a closure coefficient was tuned to it, docs/model.md) or "prediction"
    role: str = "calibration"
    #: the accepted band of the model's value (``lo <= model <= hi``; the figures draw it)
    lo: float = -math.inf
    hi: float = math.inf

    def row(self):
        m = "-" if self.model is None else f"{self.model:.3f}"
        return (self.quantity, self.paper, m, self.tolerance, "ok" if self.ok else "FAIL", self.role)


def _band(name, paper, value, lo, hi, tol_text) -> Check:
    role = "prediction" if name.startswith("pid.") else "calibration"
    return Check(
        name,
        paper,
        None if value is None else float(value),
        tol_text,
        bool(value is not None and lo <= value <= hi),
        role,
        float(lo),
        float(hi),
    )


def dominant_period(t, x) -> float:
    """Period (s) of the largest spectral peak of x(t) (mean removed, Hann window)."""
    x = np.asarray(x) - np.mean(x)
    dt = float(np.median(np.diff(t)))
    spec = np.abs(np.fft.rfft(x * np.hanning(len(x))))
    f = np.fft.rfftfreq(len(x), dt)
    k = 1 + int(np.argmax(spec[1:]))
    return 1.0 / f[k]


def longitudinal(study_path: Path):
    st = load_study(study_path)
    res = simulate(st, st.controllers[0])
    c = res.columns
    sel = c["t_s"] >= TRANSIENT_S
    uf, ug = c["u_float_mps"][sel], c["u_glider_mps"][sel]
    th = c["theta_deg"][sel]
    # encounter period of the regular wave at the mean speed (heading vs wave direction)
    w = st.waves
    k = 2 * math.pi / w.length_m
    om = math.sqrt(GRAVITY * k)
    U = float(np.mean(uf))
    heading = math.radians(float(np.mean(c["psi_float_deg"][sel])))
    om_e = abs(om - k * U * math.cos(heading - w.direction_rad))
    out = {
        "mean_speed_float_mps": float(np.mean(uf)),
        "mean_speed_glider_mps": float(np.mean(ug)),
        "speed_float_period_s": dominant_period(c["t_s"][sel], uf),
        "encounter_period_s": 2 * math.pi / om_e,
        "wave_period_s": 2 * math.pi / om,
        "pitch_mean_deg": float(np.mean(th)),
        "pitch_amplitude_deg": float((np.percentile(th, 99) - np.percentile(th, 1)) / 2),
    }
    return out, res, st


def steering(study_path: Path):
    return steering_of(load_study(study_path))


def steering_of(st):
    """Steady yaw rates, float lag and heading difference of an open-loop rudder-step study."""
    res = simulate(st, st.controllers[0])
    c = res.columns
    t = c["t_s"]
    sched = [(tt, d) for tt, d in st.controllers[0].settings["rudder_deg"]]
    changes = [tt for (tt, d), (_, d0) in zip(sched[1:], sched[:-1]) if d != d0]
    ends = [tt for tt, _ in sched[1:]][1:] + [st.duration_s]
    rf, rg, dpsi = [], [], []
    for (_t0, d), t1 in zip(sched[1:], ends):
        if abs(d) < 1e-9:
            continue
        win = (t >= t1 - 40.0) & (t < t1)  # last 40 s of each steady rudder segment
        s = np.sign(d)
        rf.append(s * np.mean(c["r_float_deg_s"][win]))
        rg.append(s * np.mean(c["r_glider_deg_s"][win]))
        dpsi.append(s * np.mean(c["psi_glider_deg"][win] - c["psi_float_deg"][win]))
    lags = [float_lag_s(t, c["r_float_deg_s"], c["r_glider_deg_s"], tc) for tc in changes]
    out = {
        "yaw_rate_float_deg_s": float(np.mean(rf)),
        "yaw_rate_glider_deg_s": float(np.mean(rg)),
        "float_lag_s": float(np.mean(lags)),
        "heading_difference_deg": float(np.mean(dpsi)),
    }
    return out, res, st


def pid(study_path: Path):
    st = load_study(study_path)
    results = [simulate(st, spec) for spec in st.controllers]
    by_target = {r.target: r for r in results}
    out = {}
    extra = {}
    for target in ("float", "glider"):
        r = by_target[target]
        out[f"{target}_target"] = result_metrics(r)
        c = r.columns
        last200 = c["t_s"] >= c["t_s"][-1] - 200.0
        ef = wrap_deg(c["setpoint_deg"] - c["psi_float_deg"])[last200]
        eg = wrap_deg(c["setpoint_deg"] - c["psi_glider_deg"])[last200]
        extra[target] = {
            "float_max_abs_err_last200_deg": float(np.max(np.abs(ef))),
            "glider_max_abs_err_last200_deg": float(np.max(np.abs(eg))),
            "float_mean_offset_last200_deg": float(np.mean(np.abs(ef))),
        }
    return out, extra, results, st


@dataclass
class Validation:
    """The outcome of :func:`run_validation`: the checks, the raw figures and the runs."""

    checks: list[Check]
    report: dict  #: JSON-ready: figures per case, checks, ok
    runs: dict  #: name -> (SimResult or list of them) for the figures
    ok: bool


def run_validation(log=print) -> Validation:
    """Run the paper's Sec. 4 cases (the shipped ``studies/paper_*.toml``) and compare."""
    log("validating against Li et al. (2019), Sec. 4 ...")
    lon, lon_res, lon_st = longitudinal(shipped_file("studies", "paper_longitudinal"))
    ste, ste_res, _ = steering(shipped_file("studies", "paper_steering"))
    pid_m, pid_x, pid_res, _ = pid(shipped_file("studies", "paper_pid"))
    T_e = lon["encounter_period_s"]
    checks = [
        _band("longitudinal.mean_speed_float_mps", "0.3", lon["mean_speed_float_mps"], 0.27, 0.33, "0.30 +- 0.03"),
        _band("longitudinal.mean_speed_glider_mps", "0.3", lon["mean_speed_glider_mps"], 0.27, 0.33, "0.30 +- 0.03"),
        _band(
            "longitudinal.|float - glider| mean speed",
            "equal",
            abs(lon["mean_speed_float_mps"] - lon["mean_speed_glider_mps"]),
            0.0,
            0.01,
            "<= 0.01",
        ),
        _band(
            "longitudinal.speed_float_period_s",
            f"wave period (encounter {T_e:.2f} s)",
            lon["speed_float_period_s"],
            0.85 * T_e,
            1.15 * T_e,
            "encounter +- 15 %",
        ),
        _band("longitudinal.pitch_mean_deg", "6", lon["pitch_mean_deg"], 3.5, 7.5, "3.5 - 7.5 (static bound 4.2)"),
        _band("longitudinal.pitch_amplitude_deg", "1", lon["pitch_amplitude_deg"], 0.5, 2.0, "0.5 - 2"),
        _band("steering.yaw_rate_float_deg_s", "3", ste["yaw_rate_float_deg_s"], 2.4, 3.6, "3.0 +- 0.6"),
        _band("steering.yaw_rate_glider_deg_s", "3", ste["yaw_rate_glider_deg_s"], 2.4, 3.6, "3.0 +- 0.6"),
        _band("steering.float_lag_s", "5", ste["float_lag_s"], 3.5, 6.5, "5 +- 1.5"),
        _band("steering.heading_difference_deg", "15", ste["heading_difference_deg"], 12.0, 18.0, "15 +- 3"),
        _band(
            "pid.float_target: float max |error| last 200 s",
            "not settled (Fig. 11)",
            pid_x["float"]["float_max_abs_err_last200_deg"],
            2.0 + 1e-9,
            math.inf,
            "> 2 deg",
        ),
        _band(
            "pid.glider_target: glider max |error| last 200 s",
            "converges (Fig. 12)",
            pid_x["glider"]["glider_max_abs_err_last200_deg"],
            0.0,
            1.0,
            "<= 1 deg",
        ),
        _band(
            "pid.glider_target: float mean |offset| last 200 s",
            "steady offset (Fig. 12)",
            pid_x["glider"]["float_mean_offset_last200_deg"],
            1.0,
            math.inf,
            ">= 1 deg",
        ),
    ]
    report = {
        "longitudinal": lon,
        "steering": ste,
        "pid": pid_m,
        "pid_checks": pid_x,
        "checks": [
            dict(quantity=c.quantity, paper=c.paper, model=c.model, tolerance=c.tolerance, ok=c.ok, role=c.role)
            for c in checks
        ],
        "ok": bool(all(c.ok for c in checks)),
    }
    runs: dict[str, SimResult | list[SimResult] | object] = {
        "longitudinal": lon_res,
        "longitudinal_study": lon_st,
        "steering": ste_res,
        "pid": pid_res,
    }
    return Validation(checks, report, runs, report["ok"])
