"""Manoeuvre metrics from a run's time series (ITTC 7.5-04-02-01, IMO MSC.137(76)).

Conventions: time zero is the rudder order; positions are midship; every threshold crossing
(90 deg, 180 deg, +-psi) is interpolated linearly between samples and every heading extremum is
refined by a parabola through the three samples around it. Lengths are in m (and in ship lengths
where the name says ``_per_length``), angles in deg, times in s.
"""

from __future__ import annotations

import math

import numpy as np


def crossing(time: np.ndarray, signal: np.ndarray, level: float, start: int = 0):
    """(time, fractional index) where ``signal`` first reaches ``level`` from below after ``start``.

    None if it never does. The crossing is interpolated linearly between the two samples around it.
    """
    above = np.nonzero(signal[start:] >= level)[0]
    if above.size == 0:
        return None
    i = start + int(above[0])
    if i == 0:
        return float(time[0]), 0.0
    s0, s1 = signal[i - 1], signal[i]
    fraction = (level - s0) / (s1 - s0)
    return float(time[i - 1] + fraction * (time[i] - time[i - 1])), i - 1 + fraction


def at_index(values: np.ndarray, fractional_index: float) -> float:
    """Linear interpolation of ``values`` at a fractional sample index."""
    i = min(int(math.floor(fractional_index)), len(values) - 2)
    fraction = fractional_index - i
    return float(values[i] + fraction * (values[i + 1] - values[i]))


def extremum(time: np.ndarray, signal: np.ndarray, start: int, stop: int, sign: float):
    """(time, value) of the largest ``sign * signal`` in samples [start, stop), parabola-refined."""
    window = sign * signal[start:stop]
    i = start + int(np.argmax(window))
    value, when = float(signal[i]), float(time[i])
    if start < i < stop - 1 and i + 1 < len(signal):
        y0, y1, y2 = signal[i - 1], signal[i], signal[i + 1]
        curvature = y0 - 2.0 * y1 + y2
        if curvature != 0.0:
            offset = 0.5 * (y0 - y2) / curvature
            if abs(offset) <= 1.0:
                value = float(y1 - 0.25 * (y0 - y2) * offset)
                when = float(time[i] + offset * (time[i + 1] - time[i]))
    return when, value


def _course_frame(x, y, psi):
    """Displacements along and across (positive to starboard) the original course."""
    dx, dy = x - x[0], y - y[0]
    c, s = math.cos(psi[0]), math.sin(psi[0])
    return dx * c + dy * s, -dx * s + dy * c


def fit_circle(x: np.ndarray, y: np.ndarray) -> tuple[float, float, float]:
    """Least-squares (algebraic) circle through points: centre x, centre y, radius [m]."""
    design = np.column_stack([x, y, np.ones_like(x)])
    solution, *_ = np.linalg.lstsq(design, x * x + y * y, rcond=None)
    cx, cy = solution[0] / 2.0, solution[1] / 2.0
    return float(cx), float(cy), float(math.sqrt(solution[2] + cx * cx + cy * cy))


def turning_circle_metrics(series, length: float, side_sign: float) -> dict:
    """Advance, transfer, tactical and steady diameters, speed ratio of a turning-circle run.

    ``series`` needs fields time, x, y, psi, speed; ``side_sign`` is +1 for a turn to starboard.
    The steady turn is the last full circle of the run (heading change beyond its end minus
    360 deg); steadiness is reported as the relative spread of yaw rate over it.
    """
    t, psi = series["time"], series["psi"]
    change = side_sign * (psi - psi[0])
    along, across = _course_frame(series["x"], series["y"], psi)
    across = side_sign * across
    result = {"advance": None, "transfer": None, "tactical_diameter": None,
              "time_to_90": None, "time_to_180": None,
              "steady_turning_diameter": None, "steady_speed_ratio": None,
              "steady_yaw_rate": None, "steady_yaw_rate_spread": None}
    at_90 = crossing(t, change, math.pi / 2)
    if at_90:
        result.update(time_to_90=at_90[0], advance=at_index(along, at_90[1]),
                      transfer=at_index(across, at_90[1]))
    at_180 = crossing(t, change, math.pi)
    if at_180:
        result.update(time_to_180=at_180[0], tactical_diameter=at_index(across, at_180[1]))
    if change[-1] >= 2.0 * math.pi + math.pi / 2:
        start = int(np.nonzero(change >= change[-1] - 2.0 * math.pi)[0][0])
        _, _, radius = fit_circle(series["x"][start:], series["y"][start:])
        yaw = side_sign * series["r"][start:] if "r" in series.dtype.names else None
        result.update(steady_turning_diameter=2.0 * radius,
                      steady_speed_ratio=float(np.mean(series["speed"][start:])
                                               / series["speed"][0]))
        if yaw is not None:
            result.update(steady_yaw_rate=math.degrees(float(np.mean(yaw))),
                          steady_yaw_rate_spread=float(np.ptp(yaw) / abs(np.mean(yaw))))
    for name in ("advance", "transfer", "tactical_diameter", "steady_turning_diameter"):
        value = result[name]
        result[f"{name}_per_length"] = None if value is None else value / length
    return result


def zigzag_metrics(series, executes, heading: float, first_sign: float,
                   angle: str = "psi") -> dict:
    """Overshoots, initial turning time and track, time to check yaw and period of a zig-zag.

    ``executes`` are the (time, rudder) orders of the run, the first at time zero; ``heading`` is
    the trigger angle [deg]; ``first_sign`` +1 when the first execute is to starboard. Overshoot k
    is the heading excess beyond ``heading`` after execute k + 1 (first overshoot: after the second
    execute). The period is the time between the second and the fourth execute's trigger crossings.
    ``angle`` is the series watched: the heading "psi", or the pitch angle "theta" of a vertical
    zig-zag (overshoots then in pitch, "time to check yaw" the time to check the pitch).
    """
    t = series["time"]
    if len(t) < 2:  # the run failed at its first step: nothing to measure
        return {"overshoots": [], "first_overshoot": None, "second_overshoot": None,
                "initial_turning_time": None, "initial_turning_distance": None,
                "time_to_check_yaw": None, "period": None,
                "execute_times": [when for when, _ in executes]}
    change = np.degrees(series[angle] - series[angle][0])
    distance = np.concatenate([[0.0], np.cumsum(0.5 * (series["speed"][1:] + series["speed"][:-1])
                                                * np.diff(t))])
    indices = [min(int(np.searchsorted(t, when - 1e-9)), len(t) - 1) for when, _ in executes]
    triggers = []  # interpolated times at which the heading reached +-heading (executes 2, 3, ...)
    sign = first_sign
    for k in range(1, len(indices)):
        hit = crossing(t, sign * change, heading, start=indices[k - 1])
        triggers.append(hit)
        sign = -sign
    overshoots, peak_times = [], []
    sign = first_sign
    for k in range(1, len(indices)):
        stop = indices[k + 1] if k + 1 < len(indices) else len(t)
        when, value = extremum(t, change, indices[k], stop, sign)
        overshoots.append(sign * value - heading)
        peak_times.append(when)
        sign = -sign
    first = triggers[0] if triggers else None
    return {
        "overshoots": overshoots,
        "first_overshoot": overshoots[0] if overshoots else None,
        "second_overshoot": overshoots[1] if len(overshoots) > 1 else None,
        "initial_turning_time": first[0] if first else None,
        "initial_turning_distance": at_index(distance, first[1]) if first else None,
        "time_to_check_yaw": (peak_times[0] - executes[1][0]) if len(executes) > 1 else None,
        "period": (triggers[2][0] - triggers[0][0]) if len(triggers) > 2 and triggers[2] else None,
        "execute_times": [when for when, _ in executes],
    }



def spiral_metrics(series, levels, hold: float) -> dict:
    """Steady yaw rate [deg/s] at each differential level of a spiral test (the mean over the
    last quarter of each ``hold`` seconds) and the loop width: the largest difference [deg/s]
    between the two visits of one level (down and up); 0 for a directionally stable craft."""
    t, r = series["time"], np.degrees(series["r"])
    rates = []
    for k in range(len(levels)):
        window = (t >= (k + 0.75) * hold - 1e-9) & (t <= (k + 1) * hold + 1e-9)
        rates.append(float(np.mean(r[window])) if np.any(window) else None)
    visits = {}
    for level, rate in zip(levels, rates):
        visits.setdefault(level, []).append(rate)
    widths = [abs(a - b) for a, b in (v for v in visits.values() if len(v) == 2)
              if a is not None and b is not None]
    return {"levels": list(levels), "steady_yaw_rates": rates,
            "loop_width": max(widths) if widths else None}


def depth_metrics(series) -> dict:
    """Depth change [m] over a run of a submersible: at the end and the largest (z down)."""
    change = series["z"] - series["z"][0]
    return {"depth_change": float(change[-1]),
            "largest_depth_change": float(change[np.argmax(np.abs(change))])}


def error_metrics(reference: np.ndarray, prediction: np.ndarray) -> dict:
    """How far ``prediction`` is from ``reference`` over a run (one channel).

    rmse; nrmse = rmse / (max - min of the reference); fit = 100 (1 - ||e|| / ||y - mean y||)
    [percent]; max_abs_error; max_relative_error = max|e| / max|y| [percent] (our reading of
    seed 000's "maximal relative error"); correlation = Pearson r.
    """
    reference = np.asarray(reference, dtype=float)
    prediction = np.asarray(prediction, dtype=float)
    if not np.all(np.isfinite(prediction)):
        return {"rmse": math.inf, "nrmse": math.inf, "fit": -math.inf,
                "max_abs_error": math.inf, "max_relative_error": math.inf, "correlation": 0.0}
    error = prediction - reference
    spread = float(np.ptp(reference))
    deviation = np.linalg.norm(reference - reference.mean())
    peak = float(np.max(np.abs(reference)))
    rmse = float(np.sqrt(np.mean(error ** 2)))
    correlation = (float(np.corrcoef(reference, prediction)[0, 1])
                   if np.std(reference) > 0 and np.std(prediction) > 0 else 0.0)
    return {"rmse": rmse, "nrmse": rmse / spread if spread > 0 else math.inf,
            "fit": float(100.0 * (1.0 - np.linalg.norm(error) / deviation)) if deviation > 0
            else -math.inf,
            "max_abs_error": float(np.max(np.abs(error))),
            "max_relative_error": 100.0 * float(np.max(np.abs(error))) / peak if peak > 0
            else math.inf,
            "correlation": correlation}
