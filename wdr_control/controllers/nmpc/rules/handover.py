"""Safe handover: after ``fallback_after`` samples in a row without a valid plan, the safe
controller keeps control until ``healthy_after`` solves in a row are valid again.

Problem: a plan that fails once in a while is covered by the safe controller's command for
that sample, but a run of failures means the prediction is not to be trusted for a while.
Mechanism: counting (this object); the safe controller runs every sample and is kept
bumpless (its ``follow``), so a handover in either direction is smooth.  Cost: up to
``healthy_after`` samples of the safe controller after the plans are valid again.  Test:
``tests/test_nmpc_rules.py``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from ....settings.toml_reader import TableReader
from .keys import RuleKeys


@dataclass(frozen=True)
class HandoverSettings:
    """``[safe]`` (flat aliases ``fallback_after``, ``healthy_after``)."""

    #: samples in a row without a valid plan that hand control to the safe controller
    fallback_after: int = 3
    #: valid solves in a row that hand it back
    healthy_after: int = 5

    @classmethod
    def read(cls, r: TableReader) -> HandoverSettings:
        k = RuleKeys(r, "safe", {"fallback_after": "fallback_after", "healthy_after": "healthy_after"})
        s = cls(
            k.integer("fallback_after", cls.fallback_after, min=1, max=1000),
            k.integer("healthy_after", cls.healthy_after, min=1, max=1000),
        )
        k.finish()
        return s


@dataclass
class HandoverCounts:
    failures: int = 0
    safe_samples: int = 0
    reasons: dict[str, int] = field(default_factory=dict)


class SafeHandover:
    """See the module docstring."""

    def __init__(self, settings: HandoverSettings):
        self.s = settings
        self.reset()

    def reset(self) -> None:
        self._fails_in_row = self._healthy_in_row = 0
        #: True while the safe controller keeps control
        self.active = False
        self.counts = HandoverCounts()

    def record(self, valid: bool, reason: str = "") -> bool:
        """This sample's plan was valid (or not, for ``reason``); True when the safe
        controller's command is to be sent."""
        if valid:
            self._fails_in_row, self._healthy_in_row = 0, self._healthy_in_row + 1
            if self.active and self._healthy_in_row >= self.s.healthy_after:
                self.active = False
        else:
            self.counts.failures += 1
            self.counts.reasons[reason] = self.counts.reasons.get(reason, 0) + 1
            self._fails_in_row, self._healthy_in_row = self._fails_in_row + 1, 0
            if self._fails_in_row >= self.s.fallback_after:
                self.active = True
        use_safe = self.active or not valid
        if use_safe:
            self.counts.safe_samples += 1
        return use_safe
