"""What each NMPC rule changes: its test scenarios run with the rule and without it.

    python benchmarks/rule_ablation.py            # every scenario (about 10 minutes on 2 cores)
    python benchmarks/rule_ablation.py --only detour-92 half-turn-85

The tests (``tests/test_nmpc_triggers.py``, ``tests/test_nmpc_substeps.py``,
``tests/test_nmpc_holding.py``) judge only the shipped NMPC by the criteria; a comparison with
the rule switched off is a measurement, not a contract (an honest improvement elsewhere may
make the rule-off variant pass too), so it lives here.  Every scenario is the test's own study
file (its second ``[[controllers]]`` entry is the variant); the rows report, for both, lost
control, settling time, overshoot, IAE, oscillation p-p and the rule's counter, and are
written to ``benchmarks/results/rule_ablation.json`` (format: ``benchmarks/report.py``).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(Path(__file__).resolve().parent)]

from report import column, write_result  # noqa: E402

from tests import test_nmpc_holding as holding  # noqa: E402
from tests import test_nmpc_substeps as substeps  # noqa: E402
from tests import test_nmpc_triggers as triggers  # noqa: E402
from wdr_control.metrics import result_lost_control, result_metrics  # noqa: E402
from wdr_control.settings import load_study  # noqa: E402
from wdr_control.simulation import simulate  # noqa: E402


def _held_out(name: str, tmp: Path, **extra) -> str:
    return triggers._stall_study(**{**triggers.HELD_OUT[name], **extra})


def scenarios(tmp: Path) -> dict[str, tuple[str, str]]:
    """name -> (study text, the rule whose effect the second entry removes)."""
    one_ratio = triggers._one_ratio_model(tmp)
    return {
        "barrier-83 (LQI vs NMPC)": (triggers.BARRIER, "the NMPC against the LQI"),
        "slow-side-92": (triggers.SLOW_SIDE, "turn direction"),
        "half-turn-72": (triggers.HALF_TURN, "wrap hysteresis"),
        "mid-run-half-turn": (triggers.MID_RUN_HALF_TURN, "immediate turn check at a change"),
        "detour-92": (_held_out("detour-92", tmp), "stall rules"),
        "other-way-55": (_held_out("other-way-55", tmp, design=one_ratio), "stall rules (one-ratio design)"),
        "against-waves-s43-61": (
            _held_out("against-waves-s43-61", tmp, other=("nmpc-one-ratio", f'model = "{one_ratio}"')),
            "orbital-flow table of the design model",
        ),
        "half-turn-85": (_held_out("half-turn-85", tmp), "turn_first_check_s"),
        "reversed-rudder-s13-8": (_held_out("reversed-rudder-s13-8", tmp), "progress check"),
        "beyond-horizon-s17-60": (_held_out("beyond-horizon-s17-60", tmp), "stall rules"),
        "fast-sea": (substeps.FAST, "RK4 step count (stable_substeps)"),
        "current-at-start-s13-52": (substeps.CURRENT_AT_START, "RK4 step count (stable_substeps)"),
        "holding-s17-33": (holding.STUDY, "holding"),
    }


COUNTERS = ("turn_switches", "detours", "model_resets", "failures", "substeps")


def _row(res, criteria) -> dict:
    m = result_metrics(res)["float"] or {}
    s = res.solver or {}
    return {
        "controller": res.controller,
        "lost_control": bool(result_lost_control(res, criteria)),
        **{k: m.get(k) for k in ("settling_time_s", "overshoot_deg", "iae_deg_s", "oscillation_pp_deg")},
        **{k: s.get(k) for k in COUNTERS if k in s},
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", nargs="*", help="scenario names (default: all)")
    args = ap.parse_args(argv)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        todo = scenarios(tmp)
        for name, (text, rule) in todo.items():
            if args.only and name not in args.only:
                continue
            p = tmp / "study.toml"
            p.write_text(text)
            st = load_study(p)
            t0 = time.perf_counter()
            runs = [_row(simulate(st, spec), st.criteria) for spec in st.controllers]
            rows.append({"scenario": name, "rule": rule, "runs": runs, "wall_s": time.perf_counter() - t0})
            print(f"\n{name} ({rule}), {time.perf_counter() - t0:.0f} s")
            for r in runs:
                cells = ", ".join(f"{k} {v:.1f}" if isinstance(v, float) else f"{k} {v}" for k, v in r.items())
                print(f"  {cells}")
    columns = [
        column("scenario", "scenario"),
        column("rule", "what the second entry lacks"),
        column("controller", "controller"),
        column("lost_control", "lost control"),
        column("settling_time_s", "settling", "s"),
        column("overshoot_deg", "overshoot", "deg"),
        column("iae_deg_s", "IAE", "deg s"),
        column("oscillation_pp_deg", "p-p", "deg"),
        *[column(k, k.replace("_", " ")) for k in COUNTERS],
    ]
    table = [{"scenario": r["scenario"], "rule": r["rule"], **run} for r in rows for run in r["runs"]]
    path = write_result(
        "rule_ablation",
        "The NMPC's rules on their test scenarios, with and without (benchmarks/rule_ablation.py)",
        "python benchmarks/rule_ablation.py",
        [{"title": "first entry: the shipped NMPC; second: the variant", "columns": columns, "rows": table}],
        [],
    )
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
