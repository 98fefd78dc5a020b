"""Pass/fail gates on surrogate-versus-plant errors, for CI pipelines.

A threshold is CHANNEL=PERCENT: the worst replay max|e|/max|y| of that channel over all compared
manoeuvres must not exceed PERCENT. Given on the command line (``--max-error psi=2``) or in a
TOML file with a table ``[max_error]`` (``psi = 2.0``).
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

from vesselfmu.plants import ConfigurationError

from .comparison import CHANNELS as COMPARED


def parse(pairs=(), toml_path=None, channels=COMPARED) -> dict[str, float]:
    """Thresholds {channel: percent} from CHANNEL=PERCENT strings and/or a TOML file; a channel
    must be one of ``channels`` (those the replays are compared on)."""
    thresholds = {}
    if toml_path is not None:
        try:
            document = tomllib.loads(Path(toml_path).read_text())
        except (OSError, tomllib.TOMLDecodeError) as error:
            raise ConfigurationError(f"cannot read thresholds {toml_path}: {error}") from None
        table = document.get("max_error")
        if not isinstance(table, dict):
            raise ConfigurationError(f"thresholds {toml_path} need a [max_error] table, e.g. "
                                     "'psi = 2.0'")
        thresholds.update(table)
    for text in pairs:
        channel, sep, value = text.partition("=")
        if not sep:
            raise ConfigurationError(f"expected CHANNEL=PERCENT, got '{text}'")
        thresholds[channel.strip()] = value
    checked = {}
    for channel, value in thresholds.items():
        if channel not in channels:
            raise ConfigurationError(f"unknown channel '{channel}'; allowed: {', '.join(channels)}")
        try:
            number = float(value)
        except (TypeError, ValueError):
            number = math.nan
        if not (math.isfinite(number) and number > 0):
            raise ConfigurationError(f"threshold for {channel} must be a number > 0 percent, got "
                                     f"{value!r}")
        checked[channel] = number
    return checked


def evaluate(comparisons, thresholds: dict[str, float]) -> list[dict]:
    """Each threshold with the worst measured error and whether it passed."""
    results = []
    for channel, limit in thresholds.items():
        worst = max(c["series_errors"][channel]["max_relative_error"] for c in comparisons)
        results.append({"channel": channel, "limit_percent": limit, "worst_percent": worst,
                        "passed": bool(worst <= limit)})
    return results
