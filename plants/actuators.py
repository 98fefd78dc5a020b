"""Actuator dynamics shared by the plants and by the surrogates that imitate them.

Rudder servo: the command saturates at +-``limit``; the angle follows it as a first-order lag
of ``time_constant`` seconds whose rate is limited to +-``rate_limit`` (MSS tanker.m: 1 s lag,
2.33 deg/s). Shaft: the command saturates to 0..``limit`` rpm; the speed follows it as a
first-order lag of ``time_constant`` seconds (MSS tanker.m: T_m = 50 s).
"""

from __future__ import annotations


def clip(value: float, limit: float) -> float:
    """``value`` limited to [-limit, limit]."""
    return min(max(value, -limit), limit)


def rudder_rate(command: float, angle: float, limit: float, rate_limit: float,
                time_constant: float) -> float:
    """Rudder angle rate [rad/s] for a command and the present angle [rad]."""
    return clip((clip(command, limit) - angle) / time_constant, rate_limit)


def shaft_acceleration(command: float, speed: float, limit: float, time_constant: float) -> float:
    """Shaft speed rate [rpm/s] for a command and the present speed [rpm] (ahead only)."""
    return (min(max(command, 0.0), limit) - speed) / time_constant
