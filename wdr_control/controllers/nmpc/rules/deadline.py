"""A real-time deadline, counted and never acted on.

A simulated closed loop is a pure function of its inputs: how long a solve took on this
machine must not change a command.  With ``deadline_ms`` > 0 the samples whose solve took
longer are counted (``deadline_misses``) and reported in one message; 0 (the default) sets no
deadline.  ``max_solve_ms`` is read as the key's former name.  Test:
``tests/test_determinism.py``.
"""

from __future__ import annotations

from dataclasses import dataclass

from ....settings.toml_reader import TableReader


@dataclass(frozen=True)
class DeadlineSettings:
    #: ms, 0: none
    deadline_ms: float = 0.0

    @classmethod
    def read(cls, r: TableReader) -> DeadlineSettings:
        if r.has("max_solve_ms") and r.has("deadline_ms"):
            raise r.error("max_solve_ms", "give deadline_ms only (max_solve_ms is its former name)")
        key = "max_solve_ms" if r.has("max_solve_ms") else "deadline_ms"
        return cls(r.number(key, cls.deadline_ms, nonnegative=True, max=3.6e6, unit="ms"))


class DeadlineMonitor:
    def __init__(self, settings: DeadlineSettings):
        self.s = settings
        self.reset()

    def reset(self) -> None:
        #: solves slower than the deadline
        self.misses = 0

    def record(self, solve_ms: float) -> None:
        """One solve's wall-clock time (ms): counted when above the deadline, nothing else."""
        if self.s.deadline_ms > 0 and solve_ms > self.s.deadline_ms:
            self.misses += 1

    def message(self, name: str, solves: int) -> list[str]:
        if not self.misses:
            return []
        return [
            f"{name}: {self.misses} of {solves} solves took longer than the real-time deadline deadline_ms = "
            f"{self.s.deadline_ms:g} ms (timing only: the commands are unchanged)"
        ]
