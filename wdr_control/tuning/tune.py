"""``wdr-control tune``: search a controller file's ``[tune]`` space on a training sweep.

Each trial is one candidate settings file (the original with the trial's values, rounded to 6
significant digits: the values scored are the values written) run on every scenario of the
training sweep by the sweep's own runner (:func:`~wdr_control.sweep.run_sweep`: its case
files, workers, engines, reach instrument and summary), and scored by
:mod:`~wdr_control.tuning.score`.  The search is Optuna's TPE sampler; trials run one after the
other, ``--workers`` runs a trial's scenarios in parallel, so the result does not depend on
scheduling.  The sampler is seeded afresh for each trial from ``(seed, completed trials)``:
the n-th candidate depends only on the seed and the trials before it, so a resumed search
draws what the uninterrupted one would have.  The first trial is the file's own values
(when they lie in the ranges), so the tuned file scores at least as well as the original.

Writes into the results folder: the tuned controller file ``<name>.toml``, ``trials.csv``,
``convergence.png``, ``tune.json`` and Optuna's journal ``optuna.log`` (for ``--resume``).
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import os
import shlex
import shutil
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from .. import __version__, interrupts
from ..errors import ConfigError, OutputError, WdrControlError
from ..output.folders import record_files, results_folder, write_text
from ..output.toml_writer import dumps
from ..settings import resolve_named_file
from ..settings.sweep_file import SweepSpec
from ..sweep import known_reach, run_sweep
from ..sweep.engines import LocalPool
from ..sweep.run import worker_count
from ..sweep.scenarios import base_document
from .score import Score, from_summary
from .space import TuneSpace, read_tune_space
from .tuned_file import TUNED_LINE, round_significant, tuned_text

#: Optuna's study name inside the journal
STUDY_NAME = "wdr-control-tune"
#: random (not model-based) trials before TPE takes over
STARTUP_TRIALS = 10
#: the scratch folder of the trial under way (removed after each trial)
TRIAL_DIR = ".trial"
#: the score columns of ``trials.csv``
SCORE_COLUMNS = ("lost", "passed", "judged", "criteria_missed", "iae_p50_deg_s", "score")


def require_optuna():
    """The ``optuna`` module, or a ConfigError naming the extra that installs it."""
    try:
        import optuna
    except ImportError:
        raise ConfigError(
            None, None, "`wdr-control tune` needs Optuna: python -m pip install 'wdr-control[tune]'"
        ) from None
    return optuna


@dataclass
class TuneResult:
    out: Path
    tuned_file: Path
    best: dict[str, Any]  #: the best trial: number, values, score
    start: dict[str, Any] | None  #: the first trial (the file's own values) if it ran
    trials: int  #: completed trials
    ran: int  #: trials run by this call
    wall_s: float
    cpu_s: float


def cpu_seconds() -> float:
    """CPU time (s) of this process and of its finished child processes (the sweep's workers)."""
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system


def _sampler_seed(seed: int, n_done: int) -> int:
    return int(np.random.SeedSequence([int(seed), int(n_done)]).generate_state(1)[0])


def _storage(optuna, path: Path):
    try:
        from optuna.storages.journal import JournalFileBackend, JournalFileOpenLock

        backend = JournalFileBackend(str(path), lock_obj=JournalFileOpenLock(str(path)))
    except ImportError:  # Optuna 3
        from optuna.storages import JournalFileOpenLock, JournalFileStorage

        backend = JournalFileStorage(str(path), lock_obj=JournalFileOpenLock(str(path)))
    return optuna.storages.JournalStorage(backend)


def _distributions(optuna, space: TuneSpace) -> dict:
    d = optuna.distributions
    return {
        p.key: d.IntDistribution(int(p.low), int(p.high), log=p.log)
        if p.integer
        else d.FloatDistribution(p.low, p.high, log=p.log)
        for p in space.params
    }


def fingerprint(space: TuneSpace, spec: SweepSpec, seed: int) -> str:
    """What decides a search (``--resume`` refuses another): the controller file, the training sweep, the seed."""
    keep = {"controller": space.path.read_text(), "sweep": spec.fingerprint(), "seed": int(seed)}
    return hashlib.sha256(json.dumps(keep, sort_keys=True).encode()).hexdigest()[:16]


def header_lines(space: TuneSpace, spec: SweepSpec, seed: int, trials: int, best: dict | None) -> list[str]:
    """The header of a tuned (or candidate) file: how it was tuned, in words; the second line is
    the :data:`~wdr_control.tuning.tuned_file.TUNED_LINE` that ``compare`` shows."""
    sweep = f"training sweep {spec.name!r} ({Path(spec.path).name}, seed {spec.seed}, {spec.n_scenarios} scenarios)"
    lines = [
        f"Tuned by `wdr-control tune` (wdr-control {__version__}) from {space.path.name}, Optuna TPE seed {seed}.",
        f"{TUNED_LINE[3:]}{trials} trials on {sweep}",
        f"tuned keys: {', '.join(p.key for p in space.params)} (ranges in [tune])",
    ]
    if best is not None:
        s = best["score"]
        lines.append(
            f"best trial {best['number']}: lost control (not forced) {s['lost']}, passed {s['passed']} of "
            f"{s['judged']} where reachable, criteria missed {s.get('criteria_missed', '-')}, median IAE "
            f"{_fmt(s['iae_p50_deg_s'], 1)} deg s, score {s['score']:.6f}"
        )
    return lines


def _fmt(v, p=1) -> str:
    return "-" if v is None else f"{v:.{p}f}"


def run_tune(
    controller: str | Path,
    spec: SweepSpec,
    trials: int = 50,
    workers: int | None = 1,
    engine: str = "local",
    seed: int = 0,
    out: str | Path | None = None,
    resume: bool = False,
    force: bool = False,
    log: Callable[[str], None] | None = None,
    plots: bool = True,
) -> TuneResult:
    """Tune ``controller`` (a controller file name or path with a ``[tune]`` table) on the
    training sweep ``spec``; see the module docstring.

    Parameters
    ----------
    trials : int
        Completed trials to reach (with ``resume``: counting those already in the journal).
    workers, engine :
        Where a trial's scenarios run (as ``wdr-control sweep``).
    seed : int
        Seeds the sampler (the training scenarios are drawn with the sweep's own seed).
    out : path, optional
        Results folder (default ``results/tune-<controller>-<sweep>``).
    log : callable, optional
        Progress lines (default: stderr).

    Raises
    ------
    ConfigError
        A bad controller file or ``[tune]`` table, Optuna missing, ``--resume`` without a search.
    KeyboardInterrupt
        After Ctrl-C; the finished trials are in the journal (``--resume`` continues).
    """
    optuna = require_optuna()
    log = log or (lambda s: print(s, file=sys.stderr, flush=True))
    cpath = resolve_named_file(str(controller), "controllers", None, "CONTROLLER")
    space = read_tune_space(cpath)
    if isinstance(trials, bool) or not isinstance(trials, int) or trials < 1:
        raise ConfigError(None, "--trials", f"expected a positive number of trials, got {trials!r}")
    out = Path(out) if out else Path("results") / f"tune-{cpath.stem}-{spec.name}"
    t0, c0 = time.perf_counter(), cpu_seconds()
    with results_folder(out, "tune", force) as held:
        res = _search(optuna, space, spec, trials, workers, engine, seed, held, resume, log, plots)
    res.wall_s, res.cpu_s = time.perf_counter() - t0, cpu_seconds() - c0
    return res


@dataclass
class _Search:
    """One search's fixed inputs (:func:`run_tune`'s arguments, checked)."""

    space: TuneSpace
    spec: SweepSpec
    trials: int
    workers: int | None
    engine: str
    seed: int
    out: Path
    #: the training scenarios' constant-rudder reach, from this process's first trial on (the
    #: same in every trial: it depends on the scenario, not on the candidate)
    reach: dict[int, dict] | None = None
    #: the worker processes kept for the whole search (local engine, more than one worker)
    pool: LocalPool | None = None

    @property
    def journal(self) -> Path:
        return self.out / "optuna.log"


def _search(optuna, space, spec, trials, workers, engine, seed, out: Path, resume, log, plots) -> TuneResult:
    job = _Search(space, spec, trials, workers, engine, seed, out)
    fp = fingerprint(space, spec, seed)
    study = _open_study(optuna, job, fp, resume)
    state = optuna.trial.TrialState
    done = _complete(study, state)
    start = space.start()
    if not done and all(p.contains(start[p.key]) for p in space.params):
        study.enqueue_trial(start)
    log(
        f"tune {space.path.name} on sweep {spec.name}: {len(space.params)} keys, {len(done)} of {trials} trials done, "
        f"{spec.n_scenarios} scenarios per trial, {workers or 'default'} worker(s) on {engine}"
    )
    n_workers = worker_count(workers)
    job.pool = LocalPool(n_workers) if engine == "local" and n_workers > 1 else None
    try:
        done, ran = _trials(optuna, study, job, done, log)
    except KeyboardInterrupt:
        n = len(_complete(study, state))
        log(f"tune: interrupted; {n} of {trials} trials kept in {job.journal}; continue with: {_resume_hint(job)}")
        raise
    finally:
        if job.pool is not None:
            job.pool.stop()
        shutil.rmtree(out / TRIAL_DIR, ignore_errors=True)
    best = _best(done)
    first = done[0] if done and done[0]["values"] == start else None
    name = f"{space.path.stem}.toml"
    text = tuned_text(space.path.read_text(), best["values"], header_lines(space, spec, seed, len(done), best))
    write_text(out, name, text)
    write_text(out, "trials.csv", trials_csv(done, space))
    if plots:
        write_text(out, "convergence.png", convergence_png(done))
    summary = {"fingerprint": fp, "controller": str(space.path), "sweep": spec.path, "seed": seed}
    summary.update(trials=len(done), best=best, start=first)
    write_text(out, "tune.json", _json(summary))
    return TuneResult(out, out / name, best, first, len(done), ran, 0.0, 0.0)


def _open_study(optuna, job: _Search, fp: str, resume: bool):
    """The Optuna study in ``job.out`` (a fresh one unless ``resume``); a trial an interrupt
    left running is marked failed (its candidate is drawn again)."""
    out, journal = job.out, job.journal
    if resume:
        old = _read_json(out / "tune.json")
        if not journal.is_file() or old is None:
            raise ConfigError(None, "--resume", f"{out}: holds no search to resume (no optuna.log / tune.json)")
        if old.get("fingerprint") != fp:
            raise OutputError(
                f"{out}: was tuned with another controller file, training sweep or seed; run without --resume"
            )
    elif journal.exists():
        journal.unlink()  # a fresh search (this folder's marker says the toolkit wrote it)
    record_files(out, ["optuna.log", "tune.json", "trials.csv", "convergence.png", f"{job.space.path.stem}.toml"])
    write_text(out, "tune.json", _json({"fingerprint": fp, "controller": str(job.space.path), "sweep": job.spec.path}))
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.create_study(
        storage=_storage(optuna, journal), study_name=STUDY_NAME, direction="minimize", load_if_exists=resume
    )
    running = optuna.trial.TrialState.RUNNING
    for t in study.get_trials(deepcopy=False, states=(running,)):
        study.tell(t.number, state=optuna.trial.TrialState.FAIL)
    return study


def _trials(optuna, study, job: _Search, done: list, log) -> tuple[list, int]:
    """Ask, evaluate, tell until ``job.trials`` trials are complete; (completed trials, trials run)."""
    state = optuna.trial.TrialState
    dists = _distributions(optuna, job.space)
    ran = 0
    while len(done) < job.trials:
        interrupts.check()  # a Ctrl-C that a library swallowed stops the search between trials
        # seeded afresh from (seed, completed trials): a resumed search draws what an uninterrupted one would
        study.sampler = optuna.samplers.TPESampler(
            seed=_sampler_seed(job.seed, len(done)), n_startup_trials=STARTUP_TRIALS
        )
        trial = study.ask(dists)
        values = {k: v if isinstance(v, int) else round_significant(float(v)) for k, v in trial.params.items()}
        t_start = time.perf_counter()
        try:
            score, rows = evaluate(
                job.space, job.spec, values, job.out / TRIAL_DIR, job.workers, job.engine, job.reach, job.pool
            )
        except WdrControlError as exc:
            study.tell(trial, state=state.FAIL)
            if not done:
                raise  # the first candidate fails: the files, not the values, are wrong
            log(f"trial #{trial.number}: failed ({exc}); left out")
            continue
        if job.reach is None:
            job.reach = known_reach(rows)
        trial.set_user_attr("values", values)
        trial.set_user_attr("score", score.as_dict())
        study.tell(trial, score.value)
        done = _complete(study, state)
        ran += 1
        best = _best(done)
        write_text(job.out, "trials.csv", trials_csv(done, job.space))
        log(
            f"trial {len(done) - 1} ({len(done)} of {job.trials}): lost {score.lost}, passed {score.passed} of "
            f"{score.judged}, criteria missed {score.criteria_missed}, IAE p50 {_fmt(score.iae_p50_deg_s)} deg s, "
            f"score {score.value:.4f}; best "
            f"{best['score']['score']:.4f} (trial {best['number']}) [{time.perf_counter() - t_start:.0f} s]"
        )
    return done, ran


def evaluate(
    space: TuneSpace,
    spec: SweepSpec,
    values: dict[str, Any],
    scratch: Path,
    workers,
    engine: str,
    reach: dict[int, dict] | None = None,
    pool: LocalPool | None = None,
) -> tuple[Score, list[dict[str, Any]]]:
    """Run one candidate (``values`` in the file ``space.path``) on every scenario of ``spec``
    with the sweep's runner, in the scratch folder ``scratch`` (replaced); its score and the
    sweep's rows.  ``reach``: the scenarios' known constant-rudder reach (not computed again);
    ``pool``: worker processes kept across trials (:class:`~wdr_control.sweep.engines.LocalPool`)."""
    shutil.rmtree(scratch, ignore_errors=True)
    scratch.mkdir(parents=True)
    name = space.path.stem
    candidate = scratch / f"{name}.toml"
    candidate.write_text(tuned_text(space.path.read_text(), values, ["candidate of a `wdr-control tune` trial"]))
    base = base_document(replace(spec, controllers=None))
    base["controllers"] = [{"name": name, "config": str(candidate)}]
    base_path = scratch / "base.toml"
    base_path.write_text(dumps(base, "the training sweep's base study with the candidate controller alone"))
    trial_spec = replace(spec, base_path=str(base_path), controllers=None)
    res = run_sweep(
        trial_spec,
        scratch / "sweep",
        workers=workers,
        engine=engine,
        plots=False,
        log=lambda *a: None,
        progress=False,
        reach=reach,
        pool=pool,
    )
    return from_summary(res.summary, name), res.rows


def _complete(study, state) -> list[dict[str, Any]]:
    """The completed trials in order, each numbered by its place among them (not by Optuna's
    trial number, which also counts a trial an interrupt cut short: a resumed search numbers
    its trials as an uninterrupted one does)."""
    trials = sorted(study.get_trials(deepcopy=False, states=(state.COMPLETE,)), key=lambda t: t.number)
    return [
        {"number": i, "values": t.user_attrs["values"], "score": t.user_attrs["score"]} for i, t in enumerate(trials)
    ]


def _best(done: list[dict[str, Any]]) -> dict[str, Any]:
    """The lowest score; a tie goes to the earlier trial."""
    return min(done, key=lambda t: (t["score"]["score"], t["number"]))


def trials_csv(done: list[dict[str, Any]], space: TuneSpace) -> str:
    """One row per completed trial: its number, values, score parts and score."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    keys = [p.key for p in space.params]
    w.writerow(["trial", *keys, *SCORE_COLUMNS, "best_so_far"])
    best = np.inf
    for t in done:
        s = t["score"]
        best = min(best, s["score"])
        w.writerow(
            [t["number"], *(t["values"][k] for k in keys)]
            + ["" if s[c] is None else s[c] for c in SCORE_COLUMNS]
            + [repr(float(best))]
        )
    return buf.getvalue()


def convergence_png(done: list[dict[str, Any]]) -> bytes:
    """Best score so far (and each trial's score) against the trial count."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    scores = np.array([t["score"]["score"] for t in done], float)
    n = np.arange(1, len(scores) + 1)
    fig, ax = plt.subplots(figsize=(7, 4), dpi=120)
    ax.plot(n, scores, "o", color="0.65", ms=4, label="trial score")
    ax.step(n, np.minimum.accumulate(scores), where="post", color="C0", lw=2, label="best so far")
    ax.set_xlabel("completed trials")
    ax.set_ylabel("score (lower is better)")
    ax.set_title(
        "score = lost x (runs + 1) + failed where reachable + m / (m + 1000 deg s), m = median IAE", fontsize=9
    )
    ax.grid(alpha=0.3)
    ax.legend(loc="upper right")
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    plt.close(fig)
    return buf.getvalue()


def _resume_hint(job: _Search) -> str:
    argv = ["wdr-control", "tune", str(job.space.path), "--sweep", job.spec.path, "--trials", str(job.trials)]
    argv += ["--seed", str(job.seed), "--out", str(job.out)]
    if job.workers:
        argv += ["--workers", str(job.workers)]
    if job.engine != "local":
        argv += ["--engine", job.engine]
    return shlex.join([*argv, "--resume"])


def _read_json(path: Path) -> dict | None:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


def _json(obj) -> str:
    return json.dumps(obj, indent=2, allow_nan=False) + "\n"
