"""Torpedo AUV with a vectored stern thruster, 6 DOF, REMUS 100-class hull.

Sources:
  T. I. Fossen, Handbook of Marine Craft Hydrodynamics and Motion Control, 2nd ed., Wiley 2021,
  section 8.4.2: the REMUS 100 model as in the MSS toolbox (VESSELS/models/remus100.m) and its
  Python port (PythonVehicleSimulator vehicles/remus100.py): a prolate spheroid of L = 1.6 m and
  diameter 0.19 m (its mass displaces the spheroid, W = B), centre of gravity 0.02 m below the
  centre of buoyancy, added mass from Lamb's k-factors (roll 0.3 I_x), linear damping from time
  constants (surge and sway 20 s, yaw 5 s) fading as exp(-3 U_r) and from relative damping in
  roll (0.3) and pitch (0.8), hull lift and drag (C_D = 0.42 on the frontal area, wetted area
  0.7 L d), cross-flow drag in sway and yaw, no Munk moments in pitch and yaw.
  Seed 003 (STARFISH AUV: a horizontal thruster plus a Voith-Schneider thrust vector, roll
  suppressed) is the reason for this plant.

Ours: the REMUS fins and propeller are replaced by one thrust vector at the stern
(x = -L/2): magnitude ``thrust`` [N] and two deflections, ``thrust_yaw_angle`` (positive turns the
nose to starboard) and ``thrust_pitch_angle`` (positive pitches the nose up), each rate-free
first-order servos (1 s, limit 30 deg); the thrust lags its command by 1 s. Roll is suppressed by
the metacentric restoring moment and roll damping; the only roll excitation is the thruster's
reaction torque, ``roll_torque_arm`` x thrust (0.0215 m: K_Q D / K_T of the REMUS propeller).
The cross-flow drag coefficient is a constant (``crossflow_drag_coefficient``; MSS interpolates
Hoerner's curve). No current.

States (15): u, v, w [m/s], p, q, r [rad/s] (body), x, y, z [m] (north, east, down), phi, theta,
psi [rad] (z-y-x Euler angles), actual thrust [N], actual yaw and pitch deflections [rad].
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .base import (VECTORED_THRUST, ConfigurationError, Plant, PlantDomainError, Signal,
                   parameter, require_positive)
from .hydro import crossflow_drag
from .surface import bisect_root

DEG = math.pi / 180.0
GRAVITY = 9.81


@dataclass(frozen=True)
class AUVParameters:
    """REMUS 100-class hull and the vectored thruster."""

    length: float = parameter(1.6, "m", "length L")
    diameter: float = parameter(0.19, "m", "hull diameter")
    water_density: float = parameter(1026.0, "kg/m3", "water density")
    metacentric_height: float = parameter(0.02, "m", "centre of gravity below the centre of "
                                          "buoyancy")
    frontal_drag_coefficient: float = parameter(0.42, "1", "C_D on the frontal area (Allen et "
                                                "al. 2000)")
    roll_added_inertia: float = parameter(0.3, "1", "A_44 / I_x")
    surge_time_constant: float = parameter(20.0, "s", "low-speed surge damping time constant")
    sway_time_constant: float = parameter(20.0, "s", "low-speed sway and heave damping time "
                                          "constant")
    yaw_time_constant: float = parameter(5.0, "s", "low-speed yaw damping time constant")
    roll_damping_ratio: float = parameter(0.3, "1", "relative damping in roll")
    pitch_damping_ratio: float = parameter(0.8, "1", "relative damping in pitch")
    crossflow_drag_coefficient: float = parameter(1.0, "1", "2-D cross-flow drag coefficient "
                                                  "(assumed)")
    thrust_limit: float = parameter(40.0, "N", "largest thrust", exposed=True)
    deflection_limit: float = parameter(30.0 * DEG, "rad", "thrust deflection limit",
                                        exposed=True)
    thrust_time_constant: float = parameter(1.0, "s", "thrust time constant")
    deflection_time_constant: float = parameter(1.0, "s", "deflection servo time constant")
    roll_torque_arm: float = parameter(0.0215, "m", "thruster reaction torque per newton")

    def validate(self) -> None:
        require_positive(self, ("length", "diameter", "water_density", "metacentric_height",
                                "frontal_drag_coefficient", "surge_time_constant",
                                "sway_time_constant", "yaw_time_constant", "thrust_limit",
                                "deflection_limit", "thrust_time_constant",
                                "deflection_time_constant"), "auv")
        if not self.diameter < self.length:
            raise ConfigurationError("the hull diameter must be smaller than its length")


def _skew(a: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


def _coriolis(mass: np.ndarray, nu: np.ndarray) -> np.ndarray:
    """C(nu) of a 6 x 6 mass matrix (Fossen 2021, eq. 3.46 / 6.43)."""
    m11, m12, m22 = mass[:3, :3], mass[:3, 3:], mass[3:, 3:]
    momentum_linear = m11 @ nu[:3] + m12 @ nu[3:]
    momentum_angular = m12.T @ nu[:3] + m22 @ nu[3:]
    top = np.hstack([np.zeros((3, 3)), -_skew(momentum_linear)])
    bottom = np.hstack([-_skew(momentum_linear), -_skew(momentum_angular)])
    return np.vstack([top, bottom])


@dataclass(frozen=True)
class _Model:
    """Constant matrices of the hull (computed once per parameter set)."""

    rigid: np.ndarray
    added: np.ndarray
    mass_inverse: np.ndarray
    mass: float
    wetted_area: float
    parasitic_drag: float
    roll_frequency: float
    pitch_frequency: float


_MODELS: dict = {}


def hull_model(p: AUVParameters) -> _Model:
    """Rigid-body and added mass (Lamb's k-factors of the spheroid) and derived constants."""
    if p in _MODELS:
        return _MODELS[p]
    a, b = 0.5 * p.length, 0.5 * p.diameter
    mass = 4.0 / 3.0 * math.pi * p.water_density * a * b * b
    inertia = np.diag([0.4 * mass * b * b, 0.2 * mass * (a * a + b * b),
                       0.2 * mass * (a * a + b * b)])
    offset = _skew(np.array([0.0, 0.0, p.metacentric_height]))
    rigid = np.block([[mass * np.eye(3), -mass * offset],
                      [mass * offset, inertia - mass * offset @ offset]])
    e = math.sqrt(1.0 - (b / a) ** 2)
    log_term = math.log((1.0 + e) / (1.0 - e))
    alpha0 = 2.0 * (1.0 - e * e) / e ** 3 * (0.5 * log_term - e)
    beta0 = 1.0 / (e * e) - (1.0 - e * e) / (2.0 * e ** 3) * log_term
    k1, k2 = alpha0 / (2.0 - alpha0), beta0 / (2.0 - beta0)
    k_prime = e ** 4 * (beta0 - alpha0) / ((2.0 - e * e) * (2.0 * e * e - (2.0 - e * e)
                                                              * (beta0 - alpha0)))
    added = np.diag([mass * k1, mass * k2, mass * k2, p.roll_added_inertia * inertia[0, 0],
                     k_prime * inertia[1, 1], k_prime * inertia[2, 2]])
    total = rigid + added
    weight = mass * GRAVITY
    area = 0.7 * p.length * p.diameter
    model = _Model(rigid=rigid, added=added, mass_inverse=np.linalg.inv(total), mass=mass,
                   wetted_area=area,
                   parasitic_drag=p.frontal_drag_coefficient * math.pi * b * b / area,
                   roll_frequency=math.sqrt(weight * p.metacentric_height / total[3, 3]),
                   pitch_frequency=math.sqrt(weight * p.metacentric_height / total[4, 4]))
    _MODELS[p] = model
    return model


def _lift_drag(p: AUVParameters, model: _Model, alpha: float, speed: float) -> np.ndarray:
    """Hull lift and drag in the vertical plane (a low-aspect-ratio wing of span d)."""
    aspect = p.diameter ** 2 / model.wetted_area
    lift_slope = math.pi * aspect / (1.0 + math.sqrt(1.0 + (aspect / 2.0) ** 2))
    lift_coefficient = lift_slope * alpha
    drag_coefficient = model.parasitic_drag + lift_coefficient ** 2 / (math.pi * 0.7 * aspect)
    dynamic = 0.5 * p.water_density * speed * speed * model.wetted_area
    drag, lift = dynamic * drag_coefficient, dynamic * lift_coefficient
    return np.array([-math.cos(alpha) * drag + math.sin(alpha) * lift, 0.0,
                     -math.sin(alpha) * drag - math.cos(alpha) * lift, 0.0, 0.0, 0.0])


def kinematics(phi: float, theta: float, psi: float) -> tuple[np.ndarray, np.ndarray]:
    """Rotation body -> NED and the Euler-angle rate matrix (z-y-x convention)."""
    cf, sf, ct, st, cp, sp = (math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta),
                              math.cos(psi), math.sin(psi))
    rotation = np.array([[cp * ct, -sp * cf + cp * st * sf, sp * sf + cp * cf * st],
                         [sp * ct, cp * cf + sf * st * sp, -cp * sf + st * sp * cf],
                         [-st, ct * sf, ct * cf]])
    rates = np.array([[1.0, sf * st / ct, cf * st / ct], [0.0, cf, -sf],
                      [0.0, sf / ct, cf / ct]])
    return rotation, rates


def derivatives(state: np.ndarray, inputs: np.ndarray, p: AUVParameters) -> np.ndarray:
    """Rate of the 15 states for held inputs (thrust [N], yaw and pitch deflection [rad])."""
    nu = np.asarray(state[:6], dtype=float)
    phi, theta, psi = (float(s) for s in state[9:12])
    thrust, yaw_angle, pitch_angle = (float(s) for s in state[12:15])
    if abs(math.cos(theta)) < 1e-6:
        raise PlantDomainError(f"pitch angle theta = {theta} rad: the Euler-angle kinematics "
                               "are singular at +-90 deg")
    model = hull_model(p)
    total = model.rigid + model.added
    speed = float(np.linalg.norm(nu[:3]))
    added_coriolis = _coriolis(model.added, nu)
    added_coriolis[4, 0] = added_coriolis[4, 3] = added_coriolis[5, 0] = added_coriolis[5, 1] = 0.0
    coriolis = _coriolis(model.rigid, nu) + added_coriolis
    fading = math.exp(-3.0 * speed)
    damping = np.diag([total[0, 0] / p.surge_time_constant * fading,
                       total[1, 1] / p.sway_time_constant * fading,
                       total[2, 2] / p.sway_time_constant,
                       total[3, 3] * 2.0 * p.roll_damping_ratio * model.roll_frequency,
                       total[4, 4] * 2.0 * p.pitch_damping_ratio * model.pitch_frequency,
                       total[5, 5] / p.yaw_time_constant * fading])
    sway_drag, yaw_drag = crossflow_drag(p.length, p.diameter, p.crossflow_drag_coefficient,
                                         p.water_density, nu[1], nu[5])
    hydrodynamic = _lift_drag(p, model, math.atan2(nu[2], nu[0]), speed)
    hydrodynamic[1] += sway_drag
    hydrodynamic[5] += yaw_drag
    weight_moment = model.mass * GRAVITY * p.metacentric_height
    restoring = np.array([0.0, 0.0, 0.0, weight_moment * math.cos(theta) * math.sin(phi),
                          weight_moment * math.sin(theta), 0.0])
    arm = 0.5 * p.length
    direction = np.array([math.cos(pitch_angle) * math.cos(yaw_angle),
                          -math.cos(pitch_angle) * math.sin(yaw_angle), math.sin(pitch_angle)])
    force = thrust * direction
    actuation = np.array([force[0], force[1], force[2], -p.roll_torque_arm * thrust,
                          arm * force[2], -arm * force[1]])
    acceleration = model.mass_inverse @ (actuation + hydrodynamic - (coriolis + damping) @ nu
                                         - restoring)
    rotation, rates = kinematics(phi, theta, psi)
    thrust_command, yaw_command, pitch_command = (float(i) for i in inputs)
    limit = p.deflection_limit
    return np.concatenate([
        acceleration, rotation @ nu[:3], rates @ nu[3:],
        [(min(max(thrust_command, 0.0), p.thrust_limit) - thrust) / p.thrust_time_constant,
         (min(max(yaw_command, -limit), limit) - yaw_angle) / p.deflection_time_constant,
         (min(max(pitch_command, -limit), limit) - pitch_angle) / p.deflection_time_constant]])


def check_inputs(inputs: np.ndarray, p: AUVParameters) -> None:
    names = ("thrust_command", "thrust_yaw_command", "thrust_pitch_command")
    for name, value in zip(names, (float(i) for i in inputs)):
        if not math.isfinite(value):
            raise PlantDomainError(f"{name} = {value}: inputs must be finite numbers")


def steady_speed(thrust: float, p: AUVParameters) -> float:
    """Straight, level speed [m/s] at ``thrust`` [N] (surge force balance, bisection)."""
    model = hull_model(p)
    total = model.rigid + model.added

    def surge_force(u: float) -> float:
        drag = _lift_drag(p, model, 0.0, u)[0]
        return thrust + drag - total[0, 0] / p.surge_time_constant * math.exp(-3.0 * u) * u

    if not thrust > 0.0:
        return 0.0
    return bisect_root(surge_force, 0.0, 100.0, f"no steady speed below 100 m/s at {thrust} N")


def initial_state(inputs: np.ndarray, p: AUVParameters, conditions) -> np.ndarray:
    """Straight and level at ``initial_depth``; surge speed ``initial_surge_speed`` or (0) the
    steady speed for the thrust command; thrust at its (saturated) command, deflections 0."""
    check_inputs(inputs, p)
    thrust = min(max(float(inputs[0]), 0.0), p.thrust_limit)
    surge = float(conditions.get("initial_surge_speed", 0.0))
    if not math.isfinite(surge) or surge < 0.0:
        raise ConfigurationError(f"initial_surge_speed must be >= 0 m/s (0: steady), got {surge}")
    if surge == 0.0:
        surge = steady_speed(thrust, p)
    state = np.zeros(15)
    state[0], state[8] = surge, float(conditions.get("initial_depth", 0.0))
    state[11], state[12] = float(conditions.get("initial_heading", 0.0)), thrust
    return state


def derived_outputs(state: np.ndarray, p: AUVParameters) -> dict:
    """Speed through the water [m/s]."""
    return {"speed": float(np.linalg.norm(state[:3]))}


AUV = Plant(
    name="auv",
    kind=VECTORED_THRUST,
    title="Torpedo AUV with a vectored thruster (REMUS 100-class hull)",
    description=__doc__.strip().split("\n")[0],
    sources=(
        "T. I. Fossen, Handbook of Marine Craft Hydrodynamics and Motion Control, 2nd ed., "
        "2021, section 8.4.2 (REMUS 100)",
        "T. I. Fossen, MSS toolbox, VESSELS/models/remus100.m",
        "Seed 003: ReLU MLP and linear models of a vectored-thrust AUV (STARFISH)",
    ),
    states=(
        Signal("u", "m/s", "surge velocity"), Signal("v", "m/s", "sway velocity"),
        Signal("w", "m/s", "heave velocity (down)"), Signal("p", "rad/s", "roll rate"),
        Signal("q", "rad/s", "pitch rate"), Signal("r", "rad/s", "yaw rate"),
        Signal("x", "m", "position north"), Signal("y", "m", "position east"),
        Signal("z", "m", "depth (down)"), Signal("phi", "rad", "roll angle"),
        Signal("theta", "rad", "pitch angle (nose up positive)"),
        Signal("psi", "rad", "heading from north, clockwise"),
        Signal("thrust", "N", "actual thrust"),
        Signal("thrust_yaw_angle", "rad", "actual yaw deflection (positive turns to starboard)"),
        Signal("thrust_pitch_angle", "rad", "actual pitch deflection (positive pitches up)"),
    ),
    inputs=(
        Signal("thrust_command", "N", "commanded thrust (saturated to 0..thrust_limit)", 20.0,
               0.0),
        Signal("thrust_yaw_command", "rad", "commanded yaw deflection (saturated)", 0.0),
        Signal("thrust_pitch_command", "rad", "commanded pitch deflection (saturated)", 0.0),
    ),
    derived=(Signal("speed", "m/s", "speed through the water"),),
    initial_conditions=(
        Signal("initial_surge_speed", "m/s", "initial surge speed; 0 starts at the steady speed "
               "for the thrust command", 0.0, 0.0),
        Signal("initial_depth", "m", "initial depth", 0.0),
        Signal("initial_heading", "rad", "initial heading", 0.0),
    ),
    default_parameters=AUVParameters(),
    derivatives=derivatives,
    initial_state=initial_state,
    derived_outputs=derived_outputs,
    check_inputs=check_inputs,
)
