"""How a sweep's ``waves.*`` keys combine with its base study's ``[waves]`` table.

A ``[waves]`` table describes one kind of sea: a regular wave (``height_m``, ``length_m``) or
an irregular one (``spectrum = "jonswap"`` or ``"pierson-moskowitz"``, ``significant_height_m``,
``peak_period_s``, ...); ``direction_deg`` belongs to every kind.  The sea of a scenario is the
kind the sweep asks for: the spectrum it sets (``waves.spectrum`` in ``[fixed]`` or
``[vary]``); without one, the base study's kind when the sweep's keys belong to it, else a
regular wave when they are ``height_m`` / ``length_m``.  The base's keys of another kind are
dropped from the scenario (``base = "default"``, a regular wave, with a swept JONSWAP sea
keeps no ``height_m``).  A sweep whose keys contradict each other is refused when it is read,
naming the sweep file and the key (:func:`check_sweep_waves`).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from ..errors import ConfigError

_IRREGULAR = ("significant_height_m", "peak_period_s", "spreading_deg", "components", "seed")
#: the keys of each kind of sea besides :data:`COMMON_KEYS` (``settings.study._waves``)
SEA_KEYS = {
    "regular": ("height_m", "length_m"),
    "jonswap": (*_IRREGULAR, "gamma"),
    "pierson-moskowitz": _IRREGULAR,
}
#: keys every kind of sea has
COMMON_KEYS = ("spectrum", "direction_deg")
#: keys a sea of each kind cannot do without
REQUIRED_KEYS = {
    "regular": ("height_m", "length_m"),
    "jonswap": ("significant_height_m", "peak_period_s"),
    "pierson-moskowitz": ("significant_height_m", "peak_period_s"),
}


def _describe(spectrum: str) -> str:
    names = {"regular": "a regular wave", "jonswap": "a JONSWAP sea", "pierson-moskowitz": "a Pierson-Moskowitz sea"}
    return names[spectrum]


def swept_waves(keys: Iterable[tuple[str, str]]) -> dict[str, str]:
    """``{waves key: where the sweep sets it}`` from ``(dotted key, where)`` pairs (only the
    ``waves.<key>`` entries), e.g. ``{"height_m": 'vary."waves.height_m"'}``."""
    return {k.split(".", 1)[1]: where for k, where in keys if k.startswith("waves.") and k.count(".") == 1}


def scenario_spectrum(base_spectrum: str, swept: Iterable[str], spectrum: str | None) -> str | None:
    """The kind of a scenario's sea: ``spectrum`` when the sweep sets it, else the base
    study's (``base_spectrum``) when the swept keys are its own, else ``"regular"`` when they
    are a regular wave's; None when neither (the keys belong to no one kind)."""
    if spectrum is not None:
        return spectrum
    own = set(swept) - set(COMMON_KEYS)
    for kind in (base_spectrum, "regular"):
        if own <= set(SEA_KEYS.get(kind, ())):
            return kind
    return None


def fit_waves(doc: dict[str, Any], swept: Iterable[str]) -> None:
    """Drop from the scenario's study dict ``doc`` (sweep values already written) the base
    study's ``[waves]`` keys that do not belong to the scenario's kind of sea (``swept``: the
    ``waves`` keys the sweep sets); a regular wave chosen by its keys drops the base's
    ``spectrum`` too."""
    waves = doc.get("waves")
    swept = set(swept)
    if not isinstance(waves, dict) or not swept - {"direction_deg"}:
        return
    spectrum = waves.get("spectrum") if "spectrum" in swept else None
    base = waves.get("spectrum", "regular") if "spectrum" not in swept else "regular"
    kind = scenario_spectrum(base if isinstance(base, str) else "regular", swept, spectrum)
    if not isinstance(kind, str) or kind not in SEA_KEYS:
        return  # not a kind of sea: the study reader names the value
    keep = set(SEA_KEYS[kind]) | set(COMMON_KEYS) | swept
    for key in [k for k in waves if k not in keep]:
        del waves[key]
    if kind == "regular" and "spectrum" not in swept:
        waves.pop("spectrum", None)


def check_sweep_waves(
    path: str | Path, base_waves: Any, swept: Mapping[str, str], spectra: Iterable[Any] | None
) -> None:
    """Refuse a sweep whose ``waves`` keys contradict each other or the base study.

    Parameters
    ----------
    path : path
        The sweep file (named in the error).
    base_waves : dict or None
        The base study's ``[waves]`` table (None: calm water).
    swept : mapping
        ``{waves key: where the sweep sets it}`` (:func:`swept_waves`).
    spectra : iterable or None
        The values ``waves.spectrum`` takes in the sweep (its ``[fixed]`` value, grid or
        ``choice`` items); None when the sweep does not set it.

    Raises
    ------
    ConfigError
        Naming the sweep file and the key: a key of another kind of sea than the spectrum the
        sweep sets, keys of two kinds without a spectrum, or a required key of the scenario's
        kind that neither the sweep nor the base sets.
    """
    base = base_waves if isinstance(base_waves, dict) else {}
    base_spectrum = base.get("spectrum", "regular") if base else "regular"
    base_spectrum = base_spectrum if isinstance(base_spectrum, str) and base_spectrum in SEA_KEYS else "regular"
    own = [k for k in swept if k not in COMMON_KEYS]
    if not own and spectra is None:
        return
    candidates = [None] if spectra is None else [s for s in spectra if isinstance(s, str) and s in SEA_KEYS]
    for spectrum in candidates:
        kind = scenario_spectrum(base_spectrum, own, spectrum)
        if kind is None:
            odd = next(k for k in own if k not in SEA_KEYS[base_spectrum] and k not in SEA_KEYS["regular"])
            base_is = f"the base study's [waves] is {_describe(base_spectrum)}" if base else "the base study is calm"
            raise ConfigError(
                path,
                swept[odd],
                f'waves.{odd} is not a key of a regular wave and {base_is}: set "waves.spectrum" '
                '("jonswap" or "pierson-moskowitz") in [fixed] or [vary] to say which sea the scenarios have',
            )
        odd = [k for k in own if k not in SEA_KEYS[kind]]
        if odd:
            raise ConfigError(
                path,
                swept[odd[0]],
                f"waves.{odd[0]} is not a key of {_describe(kind)} ({swept['spectrum']} gives "
                f'spectrum = "{kind}"): a [waves] table describes one kind of sea',
            )
        have = set(own) | (set(base) & set(SEA_KEYS[kind]))
        missing = [k for k in REQUIRED_KEYS[kind] if k not in have]
        if missing:
            why = swept.get("spectrum") or swept[own[0]]
            raise ConfigError(
                path,
                why,
                f"the scenarios' sea is {_describe(kind)}, which needs waves.{missing[0]}: set it in [fixed] or "
                f"[vary] (the base study's [waves] is {_describe(base_spectrum) if base else 'absent'})",
            )
