"""Twin-thruster USV steered by differential thrust: 3 DOF (surge, sway, yaw), Otter defaults.

Sources:
  T. I. Fossen, Handbook of Marine Craft Hydrodynamics and Motion Control, 2nd ed., Wiley 2021:
  the 3-DOF model M nu_dot + C(nu_r) nu_r + D(nu_r) nu_r = tau in relative velocities with an
  irrotational constant current.
  The Maritime Robotics Otter USV as modelled in Fossen's MSS toolbox (VESSELS/models/otter.m):
  L = 2.0 m, B = 1.08 m, hull 55 kg with its centre of gravity 0.2 m forward of midship, payload
  25 kg at the origin, yaw radius of gyration 0.25 L (hull), pontoons 0.25 m wide at +-0.395 m,
  sway and yaw time constants 1 s, surge damping from 24.4 kgf bollard pull at 6 kn, added mass
  Y_vdot = -1.5 m, N_rdot = -1.7 I_z, propeller thrust k n|n| with k = 0.01108 (ahead) and
  0.006445 (astern) per propeller (n in rad/s), propeller time constant 0.1 s.
  Seed 002 (modified back-propagation for a twin-thruster USV, YL1300M) is the reason for this
  plant; no identified parameters of its craft are published.

Ours (the 3-DOF reduction): heave, roll and pitch are left out; surge added mass is Soding's
estimate A_11 = 2.7 rho nabla^(5/3) / L^2 of the hull displacement; the sway and yaw cross-flow
drag of the two pontoons is strip theory with a constant 2-D drag coefficient
``crossflow_drag_coefficient`` (assumed 1.0; MSS interpolates Hoerner's curve); the Munk moment
(A_22 - A_11) u_r v_r is left out of yaw, as MSS otter.m did from 2021 (and offers still): with
no hull lift term N_v to balance it, it makes the 3-DOF craft spin in a cross current.

States: u, v [m/s], r [rad/s], x, y [m] (earth frame, of the origin midship), psi [rad],
port_thruster_speed, starboard_thruster_speed [rpm]. Inputs: port_thruster_command,
starboard_thruster_command [rpm] (saturated at the propeller limits), current_speed [m/s],
current_direction [rad] (the direction the current flows towards, from north, clockwise).
More thrust on the port side turns the craft to starboard (r > 0).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .base import (TWIN_THRUSTER, ConfigurationError, Plant, PlantDomainError, Signal,
                   floats, parameter, require_positive)
from .hydro import crossflow_drag
from .surface import (SURFACE_DERIVED, SURFACE_STATES, bisect_root, speed_output,
                      start_position, start_velocities, surface_initial_conditions)

GRAVITY = 9.81
RPM = 2.0 * math.pi / 60.0  # rad/s per rpm
KNOT = 1852.0 / 3600.0


@dataclass(frozen=True)
class USVParameters:
    """Otter USV particulars and the coefficients of the 3-DOF model."""

    length: float = parameter(2.0, "m", "length L")
    beam: float = parameter(1.08, "m", "beam B")
    hull_mass: float = parameter(55.0, "kg", "hull mass")
    payload_mass: float = parameter(25.0, "kg", "payload mass at the origin")
    hull_centre_of_gravity: float = parameter(0.2, "m", "hull centre of gravity forward of "
                                              "midship")
    yaw_radius_of_gyration: float = parameter(0.25, "1", "hull k_z / L")
    water_density: float = parameter(1025.0, "kg/m3", "water density")
    pontoon_beam: float = parameter(0.25, "m", "beam of one pontoon")
    pontoon_block_coefficient: float = parameter(0.4, "1", "block coefficient of a pontoon")
    thruster_offset: float = parameter(0.395, "m", "thruster distance from the centreline")
    thrust_coefficient_ahead: float = parameter(0.01108, "N s2", "k in T = k n|n|, n > 0 "
                                                "(n in rad/s)")
    thrust_coefficient_astern: float = parameter(0.006445, "N s2", "k in T = k n|n|, n < 0")
    thruster_speed_limit: float = parameter(
        math.sqrt(0.5 * 24.4 * GRAVITY / 0.01108) / RPM, "rpm",
        "largest ahead propeller speed (half the 24.4 kgf bollard pull each)", exposed=True)
    thruster_astern_limit: float = parameter(
        math.sqrt(0.5 * 13.6 * GRAVITY / 0.006445) / RPM, "rpm",
        "largest astern propeller speed (half the 13.6 kgf astern bollard pull each)")
    thruster_time_constant: float = parameter(0.1, "s", "propeller speed time constant")
    maximum_speed: float = parameter(6.0 * KNOT, "m/s", "speed at full bollard pull (6 kn); "
                                     "sets the linear surge damping")
    sway_time_constant: float = parameter(1.0, "s", "sway damping time constant")
    yaw_time_constant: float = parameter(1.0, "s", "yaw damping time constant")
    yaw_damping_quadratic: float = parameter(10.0, "s/rad", "N = N_r (1 + c |r|) r: c")
    added_mass_sway: float = parameter(1.5, "1", "-Y_vdot / hull mass")
    added_inertia_yaw: float = parameter(1.7, "1", "-N_rdot / I_z")
    crossflow_drag_coefficient: float = parameter(1.0, "1", "2-D cross-flow drag coefficient "
                                                  "(assumed)")

    def validate(self) -> None:
        """Raise :class:`ConfigurationError` for settings no craft can have."""
        require_positive(self, ("length", "beam", "hull_mass", "water_density", "pontoon_beam",
                                "thruster_offset", "thrust_coefficient_ahead",
                                "thrust_coefficient_astern", "thruster_speed_limit",
                                "thruster_astern_limit", "thruster_time_constant",
                                "maximum_speed", "sway_time_constant", "yaw_time_constant"), "usv")
        if not (math.isfinite(self.payload_mass) and self.payload_mass >= 0.0):
            raise ConfigurationError(f"payload_mass must be >= 0 kg, got {self.payload_mass}")

    @property
    def mass(self) -> float:
        return self.hull_mass + self.payload_mass

    @property
    def draft(self) -> float:
        """Draft [m] of the two pontoons carrying the total mass."""
        volume = self.mass / self.water_density
        return volume / (2.0 * self.pontoon_block_coefficient * self.pontoon_beam * self.length)


def inertia(p: USVParameters) -> tuple[np.ndarray, float, float, float]:
    """(M = M_RB + M_A (3 x 3, about the origin), A_11 [kg], A_22 [kg], x_G m [kg m])."""
    m = p.mass
    x_g = p.hull_mass * p.hull_centre_of_gravity / m
    inertia_z = (p.hull_mass * (p.yaw_radius_of_gyration * p.length) ** 2
                 + p.hull_mass * p.hull_centre_of_gravity ** 2)
    hull_volume = p.hull_mass / p.water_density
    a11 = 2.7 * p.water_density * hull_volume ** (5.0 / 3.0) / p.length ** 2
    a22 = p.added_mass_sway * p.hull_mass
    a66 = p.added_inertia_yaw * inertia_z
    matrix = np.array([[m + a11, 0.0, 0.0],
                       [0.0, m + a22, m * x_g],
                       [0.0, m * x_g, inertia_z + a66]])
    return matrix, a11, a22, m * x_g


def thrust(speed_rpm: float, p: USVParameters) -> float:
    """Thrust [N] of one propeller at ``speed_rpm``."""
    n = speed_rpm * RPM
    k = p.thrust_coefficient_ahead if n > 0.0 else p.thrust_coefficient_astern
    return k * n * abs(n)


def derivatives(state: np.ndarray, inputs: np.ndarray, p: USVParameters) -> np.ndarray:
    """Rate of [u, v, r, x, y, psi, port_thruster_speed, starboard_thruster_speed]."""
    u, v, r, _x, _y, psi, port, starboard = floats(state)
    port_command, starboard_command, current_speed, current_direction = floats(inputs)
    matrix, a11, a22, mx_g = inertia(p)
    m = p.mass
    u_c = current_speed * math.cos(current_direction - psi)
    v_c = current_speed * math.sin(current_direction - psi)
    u_r, v_r = u - u_c, v - v_c
    # Damping: linear (surge from the bollard pull at full speed; sway and yaw from the time
    # constants), quadratic in yaw, cross-flow drag in sway and yaw.
    x_u = -24.4 * GRAVITY / p.maximum_speed
    y_v = -matrix[1, 1] / p.sway_time_constant
    n_r = -matrix[2, 2] / p.yaw_time_constant
    sway_drag, yaw_drag = (2.0 * f for f in crossflow_drag(  # two pontoons
        p.length, p.draft, p.crossflow_drag_coefficient, p.water_density, v_r, r))
    port_thrust, starboard_thrust = thrust(port, p), thrust(starboard, p)
    forces = np.array([
        port_thrust + starboard_thrust + x_u * u_r
        + m * (v_r + mx_g / m * r) * r + a22 * v_r * r,       # -C_RB nu_r - C_A nu_r, surge
        y_v * v_r + sway_drag - m * u_r * r - a11 * u_r * r,  # sway
        p.thruster_offset * (port_thrust - starboard_thrust)
        + n_r * (1.0 + p.yaw_damping_quadratic * abs(r)) * r + yaw_drag
        - mx_g * u_r * r,                                     # yaw (no Munk moment: see doc)
    ])
    acceleration = np.linalg.solve(matrix, forces)
    # The current is constant in the earth frame: its body-frame velocity turns with the craft.
    acceleration += np.array([r * v_c, -r * u_c, 0.0])
    cos_psi, sin_psi = math.cos(psi), math.sin(psi)
    return np.array([
        acceleration[0], acceleration[1], acceleration[2],
        u * cos_psi - v * sin_psi, u * sin_psi + v * cos_psi, r,
        (_saturate(port_command, p) - port) / p.thruster_time_constant,
        (_saturate(starboard_command, p) - starboard) / p.thruster_time_constant,
    ])


def _saturate(command: float, p: USVParameters) -> float:
    return min(max(command, -p.thruster_astern_limit), p.thruster_speed_limit)


def straight_line_speed(thruster_speed: float, p: USVParameters) -> float:
    """Steady surge speed [m/s] with both propellers at ``thruster_speed`` [rpm] (no current)."""
    if not thruster_speed > 0.0:
        return 0.0
    total = 2.0 * thrust(_saturate(thruster_speed, p), p)
    return bisect_root(lambda u: total - 24.4 * GRAVITY / p.maximum_speed * u, 0.0, 100.0,
                       "no steady speed below 100 m/s")


def check_inputs(inputs: np.ndarray, p: USVParameters) -> None:
    """Inputs must be finite and the current speed not negative; commands saturate."""
    names = ("port_thruster_command", "starboard_thruster_command", "current_speed",
             "current_direction")
    for name, value in zip(names, (float(i) for i in inputs)):
        if not math.isfinite(value):
            raise PlantDomainError(f"{name} = {value}: inputs must be finite numbers")
    if inputs[2] < 0.0:
        raise PlantDomainError(f"current_speed = {inputs[2]} m/s must be >= 0 (set "
                               "current_direction for where it flows)")


INITIAL_CONDITIONS = surface_initial_conditions(
    "the steady straight-line speed for the mean thruster command (through the water)")


def initial_state(inputs: np.ndarray, p: USVParameters, conditions) -> np.ndarray:
    """Start: propellers at their (saturated) commands; with ``start_on_equilibrium`` at the
    steady straight-line speed for the mean of the two commands (through the water), else at
    the given (u, v, r): the 3-DOF equations hold at any velocity, astern and at rest included
    (see :func:`plants.surface.start_velocities`)."""
    check_inputs(inputs, p)
    port, starboard = _saturate(float(inputs[0]), p), _saturate(float(inputs[1]), p)
    u, v, r = start_velocities(conditions, lambda: straight_line_speed(0.5 * (port + starboard),
                                                                       p),
                               signals=INITIAL_CONDITIONS)
    return np.array([u, v, r, *start_position(conditions, INITIAL_CONDITIONS), port, starboard])


DEFAULT_PARAMETERS = USVParameters()

USV = Plant(
    name="usv",
    kind=TWIN_THRUSTER,
    title="Twin-thruster USV, differential thrust (Otter parameters)",
    description=__doc__.strip().split("\n")[0],
    sources=(
        "T. I. Fossen, Handbook of Marine Craft Hydrodynamics and Motion Control, 2nd ed., 2021",
        "T. I. Fossen, MSS toolbox, VESSELS/models/otter.m (Otter USV parameters)",
        "Seed 002: modified back-propagation identification of a twin-thruster USV",
    ),
    states=(
        *SURFACE_STATES[:6],  # u, v, r, x, y, psi of the midship origin
        Signal("port_thruster_speed", "rpm", "actual port propeller speed"),
        Signal("starboard_thruster_speed", "rpm", "actual starboard propeller speed"),
    ),
    inputs=(
        Signal("port_thruster_command", "rpm", "commanded port propeller speed (saturated)",
               500.0, -DEFAULT_PARAMETERS.thruster_astern_limit,
               DEFAULT_PARAMETERS.thruster_speed_limit),
        Signal("starboard_thruster_command", "rpm", "commanded starboard propeller speed "
               "(saturated)", 500.0, -DEFAULT_PARAMETERS.thruster_astern_limit,
               DEFAULT_PARAMETERS.thruster_speed_limit),
        Signal("current_speed", "m/s", "speed of a constant, uniform current", 0.0, 0.0),
        Signal("current_direction", "rad", "direction the current flows towards, from north "
               "clockwise", 0.0),
    ),
    derived=SURFACE_DERIVED,
    initial_conditions=INITIAL_CONDITIONS,
    default_parameters=DEFAULT_PARAMETERS,
    derivatives=derivatives,
    initial_state=initial_state,
    derived_outputs=speed_output,
    check_inputs=check_inputs,
)
