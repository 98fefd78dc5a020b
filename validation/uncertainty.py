"""Does an ensemble's spread tell where its error is? Rank correlation over a campaign.

For each replay of a comparison (:func:`validation.comparison.compare`) and each channel with a
spread output: the spread (max over the run / max|y|) against the replay error (max|e| /
max|y|). Spearman's rank correlation (scipy.stats.spearmanr) per channel over the runs and
pooled over all (run, channel) pairs: a spread useful as a warning ranks the runs by error
(goal >= 0.7). Ranks, not values: the spread of a few members underestimates the error's size
but can still order it. Diverged replays are left out (their error is not a number).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.stats import spearmanr

GOAL = 0.7


def spread_error_pairs(comparisons) -> dict[str, list[tuple[float, float]]]:
    """channel -> [(spread, error) per run] in percent, finite pairs only."""
    pairs: dict[str, list[tuple[float, float]]] = {}
    for c in comparisons:
        for channel, spread in c.get("spread", {}).items():
            error = c["series_errors"][channel]["max_relative_error"]
            if math.isfinite(spread) and math.isfinite(error):
                pairs.setdefault(channel, []).append((spread, error))
    return pairs


def _rho(pairs) -> float | None:
    if len(pairs) < 3:
        return None
    spread, error = np.array(pairs).T
    if np.ptp(spread) == 0 or np.ptp(error) == 0:
        return None
    return float(spearmanr(spread, error).statistic)


def spread_error_correlation(comparisons) -> dict | None:
    """{"per_channel": {channel: rho}, "pooled": rho, "runs": count, "goal": GOAL, "met":
    bool}, or None for a surrogate without spread outputs."""
    pairs = spread_error_pairs(comparisons)
    if not pairs:
        return None
    per_channel = {channel: _rho(values) for channel, values in pairs.items()}
    pooled = _rho([p for values in pairs.values() for p in values])
    values = list(per_channel.values()) + [pooled]
    return {"per_channel": per_channel, "pooled": pooled,
            "runs": max(len(v) for v in pairs.values()), "goal": GOAL,
            "met": all(v is not None and v >= GOAL for v in values)}
