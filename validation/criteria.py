"""IMO Standards for ship manoeuvrability, Resolution MSC.137(76) (2002), as pass/fail checks.

L is the length between perpendiculars [m], V the approach speed [m/s]. The criteria are stated
for deep, unrestricted water at full load; runs in shallow water are evaluated against the same
numbers for information only (``applies`` is False there).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

# Water deeper than this many drafts counts as deep for the criteria (ITTC: h/T > 4).
DEEP_WATER_DEPTH_RATIO = 4.0


def _by_length_over_speed(length: float, speed: float, fast: float, slow: float,
                          intercept: float, slope: float) -> float:
    """IMO's overshoot limits: ``fast`` if L/V < 10 s, ``slow`` if L/V >= 30 s, linear between."""
    ratio = length / speed
    if ratio < 10.0:
        return fast
    if ratio >= 30.0:
        return slow
    return intercept + slope * ratio


def zigzag_10_first_overshoot_limit(length: float, speed: float) -> float:
    """10/10 first overshoot limit [deg]: 10 if L/V < 10 s, 20 if L/V >= 30 s, else 5 + L/(2V)."""
    return _by_length_over_speed(length, speed, 10.0, 20.0, 5.0, 0.5)


def zigzag_10_second_overshoot_limit(length: float, speed: float) -> float:
    """10/10 second overshoot limit [deg]: 25 if L/V < 10 s, 40 if L/V >= 30 s, else
    17.5 + 0.75 L/V."""
    return _by_length_over_speed(length, speed, 25.0, 40.0, 17.5, 0.75)


@dataclass(frozen=True)
class Criterion:
    """One IMO check: measured value against its limit (value <= limit passes)."""

    name: str
    value: float | None
    limit: float
    unit: str
    applies: bool

    @property
    def passed(self) -> bool | None:
        return None if self.value is None else self.value <= self.limit

    def as_dict(self) -> dict:
        return {**asdict(self), "passed": self.passed}


def evaluate(manoeuvre: str, metrics: dict, length: float, speed: float,
             deep: bool) -> list[Criterion]:
    """The criteria that apply to one manoeuvre's metrics.

    ``manoeuvre``: "turning_circle" (any rudder; IMO asks for the maximum rudder angle),
    "zigzag10" (10/10: both overshoots and the initial turning track) or "zigzag20" (20/20).
    """
    if manoeuvre == "turning_circle":
        return [Criterion("advance", metrics["advance_per_length"], 4.5, "L", deep),
                Criterion("tactical diameter", metrics["tactical_diameter_per_length"], 5.0, "L",
                          deep)]
    if manoeuvre == "zigzag10":
        initial = metrics["initial_turning_distance"]
        return [Criterion("initial turning track", None if initial is None else initial / length,
                          2.5, "L", deep),
                Criterion("10/10 first overshoot", metrics["first_overshoot"],
                          zigzag_10_first_overshoot_limit(length, speed), "deg", deep),
                Criterion("10/10 second overshoot", metrics["second_overshoot"],
                          zigzag_10_second_overshoot_limit(length, speed), "deg", deep)]
    if manoeuvre == "zigzag20":
        return [Criterion("20/20 first overshoot", metrics["first_overshoot"], 25.0, "deg", deep)]
    return []
