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
    metric the run was too short to measure reads "not judged"."""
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
        )
    ]

    def f(v, p=1):
        return "-" if v is None else f"{v:.{p}f}"

    def steady(h, key):  # a steady-state metric the run was too short to measure (metrics.not_judged)
        return "not judged" if h and key in (h.get("not_judged") or {}) else f(h and h[key], 2)

    for name, m in metrics["controllers"].items():
        for body in ("float", "glider"):
            h = m.get(body)
            s = m.get("solver")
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
                )
            )
    return format_rows(rows)
