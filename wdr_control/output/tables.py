"""Plain-text tables for the terminal."""

from __future__ import annotations


def format_rows(rows: list[tuple[str, ...]], sep: str = "  ", rule: str = "  ") -> str:
    """Left-aligned columns, a rule of dashes under the first row."""
    widths = [max(len(str(r[i])) for r in rows) for i in range(len(rows[0]))]
    lines = [sep.join(str(c).ljust(w) for c, w in zip(r, widths)).rstrip() for r in rows]
    lines.insert(1, rule.join("-" * w for w in widths))
    return "\n".join(lines)


def format_table(metrics: dict) -> str:
    """Side-by-side metrics table of all controllers (float and glider headings); a steady-state
    metric the run was too short to measure reads "not judged".  Settling, overshoot, steady error
    and p-p are those judged (the heading below the wave band); the last columns give the raw
    heading's p-p, the wave-frequency yaw (std/p-p over the steady-state window) and the rudder's
    activity (travel per minute, share of the time at its rate limit)."""
    return format_rows(metrics_rows(metrics))


def metrics_rows(metrics: dict) -> list[tuple[str, ...]]:
    """The rows of :func:`format_table` (the first is the header)."""
    rows = [
        (
            "controller",
            "target",
            "preview s",
            "body",
            "IAE deg s",
            "settle s",
            "overshoot deg",
            "steady err deg",
            "osc p-p deg",
            "max |rudder| deg",
            "solve med/p95 ms",
            "wall s",
            "raw osc p-p deg",
            "wave yaw std/p-p deg",
            "rudder deg/min run/steady",
            "rate-limited % run/steady",
        )
    ]

    def f(v, p=1):
        return "-" if v is None else f"{v:.{p}f}"

    def pct(v):
        return f(None if v is None else 100 * v)

    def steady(h, key):  # a steady-state metric the run was too short to measure (metrics.not_judged)
        if h and key.replace("_raw", "") in (h.get("not_judged") or {}):
            return "not judged"
        return f(h and h.get(key), 2)

    for name, m in metrics["controllers"].items():
        for body in ("float", "glider"):
            h = m.get(body)
            s = m.get("solver")
            r = m.get("rudder") or {}
            rows.append(
                (
                    name if body == "float" else "",
                    (m["target"] or "open loop") if body == "float" else "",
                    f(m.get("preview_s") or 0.0, 0) if body == "float" else "",
                    body,
                    f(h and h["iae_deg_s"], 0),
                    f(h and h["settling_time_s"]),
                    f(h and h["overshoot_deg"], 2),
                    steady(h, "steady_error_deg"),
                    steady(h, "oscillation_pp_deg"),
                    f(m["rudder"]["max_abs_deg"]) if body == "float" else "",
                    (f"{s['median_ms']:.1f}/{s['p95_ms']:.1f}" if s else "-") if body == "float" else "",
                    f(m["wall_s"], 2) if body == "float" else "",
                    steady(h, "oscillation_pp_raw_deg"),
                    "not judged"
                    if h and "oscillation_pp_deg" in (h.get("not_judged") or {})
                    else f"{f(h and h.get('wave_yaw_std_deg'), 2)}/{f(h and h.get('wave_yaw_pp_deg'), 2)}",
                    f"{f(r.get('travel_deg_per_min'))}/{f(r.get('steady_travel_deg_per_min'))}"
                    if body == "float"
                    else "",
                    f"{pct(r.get('rate_limited_fraction'))}/{pct(r.get('steady_rate_limited_fraction'))}"
                    if body == "float"
                    else "",
                )
            )
    return rows


def describe_criteria(criteria) -> str:
    """The pass/fail criteria (:class:`~wdr_control.settings.Criteria`) in one line, as they
    are judged (:func:`wdr_control.metrics.judge`)."""
    c = criteria
    return (
        f"settling into +-2 deg within {c.settling_time_s:g} s of each set-point change, overshoot <= "
        f"{c.overshoot_deg:g} deg, |steady error| <= {c.steady_error_deg:g} deg and oscillation <= "
        f"{c.oscillation_pp_deg:g} deg p-p over the last 100 s, failed solves and invalid sensor samples <= "
        f"{c.max_failure_fraction * 100:g} %, control not lost (|error| > {c.lost_control_error_deg:g} deg for "
        f"> {c.lost_control_duration_s:g} s, from {c.lost_control_grace_s:g} s after a change), rudder travel <= "
        f"{c.rudder_travel_deg_per_min:g} deg/min and at its rate limit <= {c.rate_limited_fraction * 100:g} % of "
        "the time; heading judged below the wave band (docs/sweep.md)"
    )


def verdict_word(verdict: dict | None) -> str:
    """``pass``, ``FAIL`` or ``NOT JUDGED`` (every criterion it could judge met, but some could
    not be judged) of a :func:`~wdr_control.metrics.judge` verdict; ``-`` for none (open loop)."""
    if not verdict:
        return "-"
    if verdict["pass"]:
        return "pass"
    failed = [k for k, ok in verdict.items() if ok is False and k not in ("pass", "lost_control")]
    if verdict.get("lost_control") or any(k not in (verdict.get("not_judged") or {}) for k in failed):
        return "FAIL"
    return "NOT JUDGED"


def format_verdicts(metrics: dict) -> str:
    """One line per controller: its verdict against the criteria (metrics.json ``criteria``),
    the criteria it failed, and those it could not judge with the reason."""
    lines = []
    for name, word, failed, unjudged in verdict_rows(metrics)[1:]:
        if word == "-":
            lines.append(f"  {name}: not judged (open loop)")
            continue
        text = f"  {name}: {word}"
        if failed:
            text += f" (failed: {failed})"
        if unjudged:
            text += f" (not judged: {unjudged})"
        lines.append(text)
    return "\n".join(lines)


def verdict_rows(metrics: dict) -> list[tuple[str, str, str, str]]:
    """(controller, verdict, criteria failed, criteria not judged: why) per controller, after
    a header row; an open-loop entry's verdict is ``-``."""
    rows = [("controller", "verdict", "failed", "not judged")]
    for name, m in metrics["controllers"].items():
        v = m.get("criteria")
        if not v:
            rows.append((name, "-", "", ""))
            continue
        unjudged = v.get("not_judged") or {}
        failed = [k for k, ok in v.items() if ok is False and k not in ("pass", "lost_control") and k not in unjudged]
        if v.get("lost_control"):
            failed.append("lost control")
        why = f"{', '.join(unjudged)}: {'; '.join(dict.fromkeys(unjudged.values()))}" if unjudged else ""
        rows.append((name, verdict_word(v), ", ".join(failed), why))
    return rows


def sweep_rows(summary: dict) -> list[tuple[str, ...]]:
    """Per controller of a sweep's summary.json: runs, pass rate (all runs, and where the plant
    allows settling), lost control (all, and where the plant does not force it), IAE
    p50/p90/max (deg s); the first row is the header."""
    head = ("controller", "preview s", "runs", "pass rate", "pass where reachable", "lost control", "lost not forced")
    rows = [head + ("IAE p50 deg s", "IAE p90 deg s", "IAE max deg s")]

    def f(v, p=0):
        return "-" if v is None else f"{v:.{p}f}"

    reach = summary.get("reach") or {}
    # no scenario assessed by the reach instrument (set-point schedules): its two columns are "-"
    unassessed = bool(reach.get("not_assessed")) and len(reach["not_assessed"]) >= summary.get("scenarios", 0)
    for name, c in summary["controllers"].items():
        i = c["iae_deg_s"]
        rows.append(
            (
                name,
                f(c.get("preview_s") or 0.0),
                str(c["runs"]),
                "-" if c["pass_rate"] is None else f"{c['pass_rate'] * 100:.0f} %",
                "-" if unassessed else f"{c.get('passed_where_reachable', '-')} of {c.get('reachable_runs', '-')}",
                f"{c['lost_control']} ({f((c['lost_control_rate'] or 0) * 100)} %)",
                "-" if unassessed else str(c.get("lost_control_not_forced", "-")),
                f(i["p50"]),
                f(i["p90"]),
                f(i["max"]),
            )
        )
    return rows
