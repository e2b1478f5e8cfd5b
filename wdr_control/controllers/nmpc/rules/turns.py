"""Turn direction and stalled turns (weather-vaning barriers; ``docs/nmpc.md``).

Problem: a current or the waves' yaw moment can make an arc of headings uncrossable at full
rudder; the NMPC's 40-s horizon is shorter than such a turn and cannot tell which way round
arrives.  Mechanism: while the error is above ``check_deg``, every ``check_every_s`` the
prediction model is rolled out over ``lookahead_s`` at full rudder to either side
(:mod:`..turn_direction`); the other way round is committed (:mod:`.way_round`) when it
arrives more than ``margin_s`` earlier (once the way has changed for a set point, only if this
way has stalled too: ``keep_switched``; the arrival times swing with the current estimate, and
a turn that flip-flops between the ways loses the time it needs), or when the turn has stalled (|error| fell by less
than ``stall_deg`` since the previous check) twice in a row (once per set point).  A stalled
turn whose rudder side does not arrive while the other side does (the same way round, by a
detour) flies that roll-out (full rudder, no plan) until a check says it no longer arrives
or its arrival is inside the horizon.  Cost: two roll-outs every 10 s of a large error.  Test:
``tests/test_nmpc_triggers.py`` (closed loop), ``tests/test_nmpc_rules.py`` (the rule alone).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ....estimation.disturbances import ModelInputs
from ....settings.toml_reader import TableReader
from ..transcription import MultipleShooting
from ..turn_direction import TurnDirection
from .keys import RuleKeys
from .way_round import WayRound, WayRoundSettings

_ALIASES = {
    "check_deg": "turn_check_deg",
    "check_every_s": "turn_check_every_s",
    "lookahead_s": "turn_lookahead_s",
    "margin_s": "turn_margin_s",
    "first_check_s": "turn_first_check_s",
    "release_deg": "turn_release_deg",
    "wrap_hysteresis_deg": "wrap_hysteresis_deg",
    "stall_deg": "turn_stall_deg",
    "keep_switched": "turn_keep_switched",
}


@dataclass(frozen=True)
class TurnSettings:
    """``[turn]`` (flat aliases ``turn_<key>``, and ``wrap_hysteresis_deg``); SI, rad."""

    #: rad, the rule works while |error| is above this (and counts arrival within it)
    check: float = math.radians(30.0)
    #: s, between checks
    check_every_s: float = 10.0
    #: s, length of the roll-outs
    lookahead_s: float = 200.0
    #: s, the other way round must arrive this much earlier
    margin_s: float = 20.0
    #: s, a near-half turn set at the first sample is decided after this long
    first_check_s: float = 3.0
    #: rad, a stalled turn made less progress than this between checks (0: both stall rules off)
    stall: float = math.radians(2.0)
    #: once the way round has changed for a set point, the arrival times reverse it again only
    #: when this way has stalled too (hysteresis; False: at any check, as before)
    keep_switched: bool = True
    way: WayRoundSettings = WayRoundSettings()

    @classmethod
    def read(cls, r: TableReader) -> TurnSettings:
        k = RuleKeys(r, "turn", _ALIASES)
        deg = math.radians
        s = cls(
            check=deg(k.number("check_deg", 30.0, nonnegative=True, max=180.0, unit="deg")),
            check_every_s=k.number("check_every_s", 10.0, positive=True, max=3600.0, unit="s"),
            lookahead_s=k.number("lookahead_s", 200.0, positive=True, max=3600.0, unit="s"),
            margin_s=k.number("margin_s", 20.0, nonnegative=True, max=3600.0, unit="s"),
            first_check_s=k.number("first_check_s", 3.0, nonnegative=True, max=3600.0, unit="s"),
            way=WayRoundSettings(
                release=deg(k.number("release_deg", 90.0, positive=True, max=180, unit="deg")),
                wrap_hysteresis=deg(k.number("wrap_hysteresis_deg", 30.0, nonnegative=True, max=90, unit="deg")),
            ),
            stall=deg(k.number("stall_deg", 2.0, nonnegative=True, max=90, unit="deg")),
            keep_switched=k.boolean("keep_switched", True),
        )
        k.finish()
        return s


class TurnRule:
    """See the module docstring.

    Parameters
    ----------
    settings : TurnSettings
    ms : MultipleShooting
        The prediction (its period, horizon, rudder limits, shooting interval).
    i_psi : int
        Reduced-state index of the controlled heading.
    compile : bool
        Roll out ``ms`` on compiled C (:class:`~..turn_direction.TurnDirection`).
    """

    def __init__(self, settings: TurnSettings, ms: MultipleShooting, i_psi: int, compile: bool = False):
        self.s = settings
        self.way = WayRound(settings.way)
        self.rollouts = TurnDirection(ms, i_psi, settings.lookahead_s, compile)
        self.Ts, self.horizon_s = ms.Ts, ms.N * ms.Ts
        self.reset()

    def use(self, ms: MultipleShooting, compile: bool = False) -> None:
        self.rollouts.use(ms, compile)

    def reset(self) -> None:
        self.way.reset()
        self._next_check = 0
        #: rudder side (+-1) of a detour being flown, 0: none
        self.detour = 0
        #: the next plan starts from the held rudder (a detour handed over)
        self.hold_start = False
        self._check_err = math.inf  # |error| (rad) at the previous check
        self._stalled = 0  # checks in a row at which the turn was stalled
        self._stall_switched = False  # the way round was changed for a stall (once per set point)
        self._switched = False  # the way round was changed for this set point
        #: how often the way round was changed, and detours flown
        self.switches = self.detours = 0

    def _every(self) -> int:
        return round(self.s.check_every_s / self.Ts)

    def new_setpoint(self, target: float, psi: float, k: int, first: bool) -> None:
        """A new set point ``target`` (rad) at sample ``k``: its turn is judged afresh.  The
        first check waits ``check_every_s`` for a first current estimate, except for a
        near-half turn: decided at once when the estimator has run, after ``first_check_s``
        when the set point comes with the first sample."""
        ambiguous = self.way.ambiguous(target, psi)
        self.way.reset()
        self.detour, self._check_err, self._stalled, self._stall_switched = 0, math.inf, 0, False
        self._switched = False
        wait = self._every()
        if ambiguous:
            wait = round(self.s.first_check_s / self.Ts) if first else 0
        self._next_check = k + wait

    def check(self, k: int, x: np.ndarray, sp0: float, d_meas: float, cmd_prev: float, inputs: ModelInputs) -> bool:
        """The check of sample ``k`` (estimate ``x``, first set point ``sp0`` rad as unwrapped,
        measured rudder, previous command, disturbance inputs); True when the way round
        changed (the set points are then formed again and the plan starts cold)."""
        e0 = float(sp0 - x[self.rollouts.i_psi])
        if abs(e0) < self.s.check:
            self.hold_start = self.hold_start or bool(self.detour)
            self.detour, self._check_err, self._stalled = 0, math.inf, 0
            return False
        if k < self._next_check:
            return False
        self._next_check = k + self._every()
        ro = self.rollouts.rollouts(x, d_meas, float(sp0), self.s.check, inputs)
        stalled = self.s.stall > 0 and self._check_err - abs(e0) < self.s.stall
        self._stalled = self._stalled + 1 if stalled else 0
        self._check_err = abs(e0)
        arrive = self.rollouts.by_way(ro)
        way = 1 if e0 > 0 else -1
        # the other way round when it arrives sooner by the margin, or (once per set point) when
        # this way has stalled at two checks in a row although the prediction says it arrives:
        # the prediction model is wrong about this way, so the other is tried
        retry = self._stalled >= 2 and not self._stall_switched and math.isfinite(arrive[-way])
        # once the way round has changed for this set point, the model's arrival times (which
        # swing with the current estimate from one check to the next) no longer reverse it
        # alone: this way must have stalled at two checks in a row as well (hysteresis)
        kept = self.s.keep_switched and self._switched and self._stalled < 2
        sooner = arrive[-way] + self.s.margin_s < arrive[way] and not kept
        if sooner or retry:
            self.way.committed, self.detour = -way, 0
            self._stall_switched = self._stall_switched or retry
            self._switched = True
            self._check_err, self._stalled = math.inf, 0
            self.switches += 1
            return True
        self._detours(k, ro, way, stalled, 1 if cmd_prev > 0 else -1)
        return False

    def _detours(self, k: int, ro: dict, way: int, stalled: bool, side_in_use: int) -> None:
        """A stalled turn: the rudder side in use does not arrive, the other side does, this way
        round (first away from the set point, then back past the start): fly that roll-out."""
        side = self.detour or side_in_use
        if self.detour:
            # checked every sample while flown; handed to the plan once the arrival is inside its
            # horizon with check_every_s to spare (the plan then brakes), warm-started from the
            # roll-out itself (the held rudder)
            self._next_check = k + 1
            arrival = ro[side][0]
            if not math.isfinite(arrival) or arrival <= self.horizon_s - self.s.check_every_s:
                self.hold_start = math.isfinite(arrival)
                self.detour = 0
                self._next_check = k + self._every()
        elif stalled and not math.isfinite(ro[side][0]) and math.isfinite(ro[-side][0]) and ro[-side][1] == way:
            self.detour = -side
            self.detours += 1
        elif self._stalled >= 2:
            # stalled twice in a row, and every roll-out that arrives this way round arrives
            # beyond the plan's horizon (less the check period): the plan cannot see that
            # holding full rudder gets there, so the soonest such roll-out is flown
            soonest = min(((ro[s][0], s) for s in (1, -1) if ro[s][1] == way and math.isfinite(ro[s][0])), default=None)
            if soonest and soonest[0] > self.horizon_s - self.s.check_every_s:
                self.detour = soonest[1]
                self.detours += 1
