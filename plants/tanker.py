"""The Esso 190,000 dwt tanker of Van Berlekom & Goddard (1972) with rudder, shaft and water depth.

Sources:
  W. B. van Berlekom and T. A. Goddard, "Maneuvering of large tankers", Trans. SNAME 80 (1972).
  The equations and coefficients as published in T. I. Fossen's MSS toolbox
  (CRAFT/SHIP/models/tanker.m) and its Python port (PythonVehicleSimulator vehicles/tanker.py).
  Seed 000 (MDRBFN vessel manoeuvring model) uses this ship with a 35 deg, 2.33 deg/s rudder.
  Named "Esso 190k dwt tanker" here: the real Esso Osaka is a different, 278,000 dwt ship.

Particulars: L = 304.8 m, B = 47.17 m, draft T = 18.46 m, mass 225,500 t, 16 kn at 80 rpm.

States: u, v [m/s], r [rad/s], x, y [m] (midship, earth frame), psi [rad], rudder_angle [rad],
shaft_speed [rpm]. Inputs: rudder_command [rad], shaft_speed_command [rpm], water_depth [m].

Sign: the source's rudder angle is positive to port (its N_ccd < 0 gives a negative yaw moment for
a positive angle). Here ``rudder_angle`` follows the project convention (positive turns to
starboard) and the physics uses ``delta = -rudder_angle``; that is the only sign change.

The ship is not mirror-symmetric: the propeller terms Y_T and N_T give a side force and yaw moment
in straight running with zero rudder, so port and starboard manoeuvres differ slightly.

Validity: ahead motion only (u > 0, shaft speed 0..n_max rpm; the rudder inflow formula has no
astern branch, the drift angle is atan(v / u)) and water deeper than 18.5 m, so a start from
given velocities needs initial_surge_speed > 0. Shallow water enters through z = T / (h - T).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .actuators import rudder_rate, shaft_acceleration
from .base import (SHIP, ConfigurationError, Plant, PlantDomainError, floats, parameter,
                   require_positive)
from .surface import (SURFACE_DERIVED, SURFACE_INITIAL_CONDITIONS, SURFACE_STATES,
                      bisect_root, speed_output, straight_running, surface_inputs)

DEG = math.pi / 180.0


@dataclass(frozen=True)
class TankerParameters:
    """Particulars, actuator settings and hydrodynamic coefficients of the Esso 190k dwt tanker.

    Coefficients are those of MSS ``tanker.m`` (non-dimensional in the Bis system, used with
    u, v in m/s, r in rad/s and n in rev/s exactly as there).
    """

    length: float = parameter(304.8, "m", "length between perpendiculars L")
    beam: float = parameter(47.17, "m", "beam B")
    draft: float = parameter(18.46, "m", "draft T")
    mass: float = parameter(225.5e6, "kg", "mass (225,500 t)")
    yaw_radius_of_gyration: float = parameter(
        0.25, "1", "k_z / L, assumed (typical tanker value); only splits rigid-body and added "
        "inertia in hydrodynamic_forces, the free-running motion does not depend on it")
    minimum_water_depth: float = parameter(18.5, "m", "shallowest water the model accepts")
    rudder_limit: float = parameter(35.0 * DEG, "rad", "rudder angle limit (seed 000: 35 deg)",
                                    exposed=True)
    rudder_rate_limit: float = parameter(2.33 * DEG, "rad/s", "rudder rate limit (2.33 deg/s)",
                                         exposed=True)
    rudder_time_constant: float = parameter(1.0, "s", "rudder servo lag")
    shaft_speed_limit: float = parameter(80.0, "rpm", "maximum shaft speed n_max", exposed=True)
    shaft_time_constant: float = parameter(50.0, "s", "shaft speed time constant T_m")
    # Propeller and rudder inflow.
    t: float = parameter(0.22, "1", "thrust deduction factor")
    cun: float = parameter(0.605, "1", "rudder inflow coefficient c_un")
    cnn: float = parameter(38.2, "1", "rudder inflow coefficient c_nn")
    Tuu: float = parameter(-0.00695, "1", "thrust coefficient T_uu")
    Tun: float = parameter(-0.00063, "1", "thrust coefficient T_un")
    Tnn: float = parameter(0.0000354, "1", "thrust coefficient T_nn")
    # Inertia and linear terms.
    m11: float = parameter(1.050, "1", "1 - X_udot")
    m22: float = parameter(2.020, "1", "1 - Y_vdot")
    m33: float = parameter(0.1232, "1", "k_z^2 - N_rdot")
    d11: float = parameter(2.020, "1", "1 + X_vr")
    d22: float = parameter(-0.752, "1", "Y_ur - 1")
    d33: float = parameter(-0.231, "1", "N_ur - x_G")
    # Surge.
    Xuu: float = parameter(-0.0377, "1", "X_uu")
    Xvv: float = parameter(0.3, "1", "X_vv")
    Xuuz: float = parameter(-0.0061, "1", "X_uuz (shallow water)")
    Xudotz: float = parameter(-0.05, "1", "X_udotz (shallow water)")
    Xvrz: float = parameter(0.387, "1", "X_vrz (shallow water)")
    Xccdd: float = parameter(-0.093, "1", "X_ccdd")
    Xccbd: float = parameter(0.152, "1", "X_ccbd")
    Xvvzz: float = parameter(0.0125, "1", "X_vvzz (shallow water)")
    # Sway.
    Yuv: float = parameter(-1.205, "1", "Y_uv")
    Yvv: float = parameter(-2.400, "1", "Y_vv")
    YT: float = parameter(0.04, "1", "Y_T (propeller side force)")
    Yvdotz: float = parameter(-0.387, "1", "Y_vdotz (shallow water)")
    Yurz: float = parameter(0.182, "1", "Y_urz (shallow water)")
    Yvvz: float = parameter(-1.5, "1", "Y_vvz (shallow water)")
    Yccd: float = parameter(0.208, "1", "Y_ccd")
    Yccbbd: float = parameter(-2.16, "1", "Y_ccbbd")
    Yccbbdz: float = parameter(-0.191, "1", "Y_ccbbdz (shallow water)")
    # Yaw.
    Nuv: float = parameter(-0.451, "1", "N_uv")
    Nvr: float = parameter(-0.300, "1", "N_vr")
    NT: float = parameter(-0.02, "1", "N_T (propeller yaw moment)")
    Nrdotz: float = parameter(-0.0045, "1", "N_rdotz (shallow water)")
    Nurz: float = parameter(-0.047, "1", "N_urz (shallow water)")
    Nvrz: float = parameter(-0.120, "1", "N_vrz (shallow water)")
    Nuvz: float = parameter(-0.241, "1", "N_uvz (shallow water)")
    Nccd: float = parameter(-0.098, "1", "N_ccd")
    Nccbbd: float = parameter(0.688, "1", "N_ccbbd")
    Nccbbdz: float = parameter(0.344, "1", "N_ccbbdz (shallow water)")

    def validate(self) -> None:
        """Raise :class:`ConfigurationError` for settings no ship can have."""
        require_positive(self, ("length", "beam", "draft", "mass", "yaw_radius_of_gyration",
                                "rudder_limit", "rudder_rate_limit", "rudder_time_constant",
                                "shaft_speed_limit", "shaft_time_constant"), "tanker")
        if self.rudder_limit > 90.0 * DEG:
            raise ConfigurationError(f"rudder_limit must be at most pi/2 rad (90 deg), got "
                                     f"{self.rudder_limit} rad")
        if not self.minimum_water_depth > self.draft:
            raise ConfigurationError(f"minimum_water_depth ({self.minimum_water_depth} m) must "
                                     f"exceed the draft ({self.draft} m)")


def depth_parameter(water_depth: float, params: TankerParameters) -> float:
    """Shallow-water parameter z = T / (h - T): 0 in infinitely deep water."""
    return params.draft / (water_depth - params.draft)


def _check_depth(water_depth: float, params: TankerParameters) -> None:
    if not (water_depth > params.minimum_water_depth and math.isfinite(water_depth)):
        raise PlantDomainError(
            f"water_depth = {water_depth} m: the tanker model needs a finite depth greater than "
            f"{params.minimum_water_depth} m (draft {params.draft} m)")


def _generalised_forces(u: float, v: float, r: float, rudder_angle: float, shaft_speed: float,
                        water_depth: float, p: TankerParameters):
    """The model's right-hand sides g_X, g_Y, g_LN and effective inertias m11, m22, m33 at depth.

    u_dot = g_X / m11, v_dot = g_Y / m22, r_dot = g_LN / (L^2 m33) (MSS tanker.m).
    """
    if not u > 0.0:
        raise PlantDomainError(f"surge speed u = {u} m/s: the tanker model is valid for ahead "
                               "motion only (u > 0)")
    _check_depth(water_depth, p)
    L = p.length
    z = depth_parameter(water_depth, p)
    delta = -rudder_angle  # source convention: positive rudder to port
    n = shaft_speed / 60.0  # rev/s
    beta = math.atan(v / u)
    c2 = p.cun * u * n + p.cnn * n * n
    c = math.sqrt(c2) if c2 > 0.0 else 0.0
    cc = abs(c) * c
    yuvz = -0.85 * (1.0 - 0.8 / z) if z >= 0.8 else 0.0
    g_t = p.Tuu * u * u / L + p.Tun * u * n + L * p.Tnn * abs(n) * n
    bbd = abs(beta) * beta * abs(delta)

    g_x = (p.Xuu * u * u + L * p.d11 * v * r + p.Xvv * v * v + p.Xccdd * cc * delta * delta
           + p.Xccbd * cc * beta * delta + L * g_t * (1.0 - p.t) + p.Xuuz * u * u * z
           + L * p.Xvrz * v * r * z + p.Xvvzz * v * v * z * z) / L
    g_y = (p.Yuv * u * v + p.Yvv * abs(v) * v + p.Yccd * cc * delta + L * p.d22 * u * r
           + p.Yccbbd * cc * bbd + p.YT * g_t * L + L * p.Yurz * u * r * z + yuvz * u * v * z
           + p.Yvvz * abs(v) * v * z + p.Yccbbdz * cc * bbd * z) / L
    g_ln = (p.Nuv * u * v + L * p.Nvr * abs(v) * r + p.Nccd * cc * delta + L * p.d33 * u * r
            + p.Nccbbd * cc * bbd + L * p.NT * g_t + L * p.Nurz * u * r * z + p.Nuvz * u * v * z
            + L * p.Nvrz * abs(v) * r * z + p.Nccbbdz * cc * bbd * z)
    m11 = p.m11 - p.Xudotz * z
    m22 = p.m22 - p.Yvdotz * z
    m33 = p.m33 - p.Nrdotz * z
    return g_x, g_y, g_ln, m11, m22, m33


def derivatives(state: np.ndarray, inputs: np.ndarray, p: TankerParameters) -> np.ndarray:
    """Rate of [u, v, r, x, y, psi, rudder_angle, shaft_speed] for held inputs (SI, rpm/s)."""
    u, v, r, _x, _y, psi, rudder_angle, shaft_speed = floats(state)
    rudder_command, shaft_speed_command, water_depth = floats(inputs)
    g_x, g_y, g_ln, m11, m22, m33 = _generalised_forces(u, v, r, rudder_angle, shaft_speed,
                                                        water_depth, p)
    cos_psi, sin_psi = math.cos(psi), math.sin(psi)
    return np.array([
        g_x / m11,
        g_y / m22,
        g_ln / (p.length * p.length * m33),
        u * cos_psi - v * sin_psi,
        u * sin_psi + v * cos_psi,
        r,
        rudder_rate(rudder_command, rudder_angle, p.rudder_limit, p.rudder_rate_limit,
                    p.rudder_time_constant),
        shaft_acceleration(shaft_speed_command, shaft_speed, p.shaft_speed_limit,
                           p.shaft_time_constant),
    ])


def hydrodynamic_forces(kinematics, rudder_angle: float, shaft_speed: float, water_depth: float,
                        p: TankerParameters) -> tuple[float, float, float]:
    """Hull, rudder and propeller forces X, Y [N] and yaw moment N [N m] for prescribed motion.

    ``kinematics`` = (u, v, r, u_dot, v_dot, r_dot) in m/s, rad/s and their rates; rudder angle
    in rad (project sign), shaft speed in rpm, depth in m. These are what a captive (PMM)
    dynamometer measures: the rigid-body equations m (u_dot - v r) = X, m (v_dot + u r) = Y,
    I_z r_dot = N (origin at midship, x_G = 0 assumed, I_z = m (k_z L)^2) hold for free motion.
    """
    u, v, r, u_dot, v_dot, r_dot = (float(k) for k in kinematics)
    g_x, g_y, g_ln, m11, m22, m33 = _generalised_forces(u, v, r, rudder_angle, shaft_speed,
                                                        water_depth, p)
    L = p.length
    kz2 = p.yaw_radius_of_gyration ** 2
    x_force = p.mass * (g_x - v * r + (1.0 - m11) * u_dot)
    y_force = p.mass * (g_y + u * r + (1.0 - m22) * v_dot)
    n_moment = p.mass * (g_ln + (kz2 - m33) * L * L * r_dot)
    return x_force, y_force, n_moment


def straight_line_speed(shaft_speed: float, water_depth: float, p: TankerParameters) -> float:
    """Surge speed u [m/s] at which surge force balances at the given shaft speed [rpm] and depth.

    Straight line means rudder amidships and v = r = 0 (the small propeller side force and yaw
    moment Y_T, N_T are left to act from there, as in MSS). Solved by bisection to 1e-12 m/s.
    """
    _check_depth(water_depth, p)
    if not shaft_speed > 0.0:
        raise ConfigurationError(f"no ahead equilibrium at shaft speed {shaft_speed} rpm; give a "
                                 "shaft speed > 0 rpm, or set start_on_equilibrium = false and "
                                 "an initial surge speed > 0 m/s")

    def surge_force(u: float) -> float:
        return _generalised_forces(u, 0.0, 0.0, 0.0, shaft_speed, water_depth, p)[0]

    return bisect_root(surge_force, 1e-6, 1000.0,
                       f"no surge equilibrium below 1000 m/s at {shaft_speed} rpm")


check_inputs, initial_state = straight_running(_check_depth, straight_line_speed,
                                               "the tanker model")


TANKER = Plant(
    name="tanker",
    kind=SHIP,
    title="Esso 190k dwt tanker (Van Berlekom & Goddard 1972)",
    description=__doc__.strip().split("\n")[0],
    sources=(
        "W. B. van Berlekom and T. A. Goddard, Maneuvering of large tankers, Trans. SNAME 80, 1972",
        "T. I. Fossen, MSS toolbox, CRAFT/SHIP/models/tanker.m (coefficients as published there)",
        "Seed 000: multi-output dynamic RBF network vessel manoeuvring model (35 deg, 2.33 deg/s)",
    ),
    states=SURFACE_STATES,
    inputs=surface_inputs(shaft_start=80.0, shaft_limit=TankerParameters().shaft_speed_limit,
                          minimum_depth=TankerParameters().minimum_water_depth, deep_water=1000.0),
    derived=SURFACE_DERIVED,
    initial_conditions=SURFACE_INITIAL_CONDITIONS,
    default_parameters=TankerParameters(),
    derivatives=derivatives,
    initial_state=initial_state,
    derived_outputs=speed_output,
    check_inputs=check_inputs,
    hydrodynamic_forces=hydrodynamic_forces,
    yaw_sway_coefficients=("Nuv", "Nuvz"),
)
