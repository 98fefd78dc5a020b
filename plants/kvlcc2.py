"""KVLCC2 (7 m model) by the MMG standard method of Yasukawa & Yoshimura (2015), 3 DOF.

Sources:
  H. Yasukawa and Y. Yoshimura, "Introduction of MMG standard method for ship maneuvering
  predictions", J. Mar. Sci. Technol. 20 (2015) 37-52, doi 10.1007/s00773-014-0293-y: the model
  structure, the wake formula and the KVLCC2 7 m parameter set (as also published with the PyPI
  package shipmmg). Rudder rate 15.68 deg/s at model scale (2.32 deg/s full scale, SIMMAN 2008);
  approach speed 1.179 m/s (Fn 0.142).

Particulars: L_pp = 7.00 m, B = 1.27 m, d = 0.46 m, displacement 3.27 m^3 (sea water, 1025
kg/m^3), x_G = 0.25 m forward of midship, k_zz = 0.25 L.

Equations (origin at midship, v the midship sway velocity; U = sqrt(u^2 + v^2),
beta = atan2(-v, u), v' = v / U, r' = r L / U, all consistently at midship):

  (m + m_x) u_dot - (m + m_y) v r - x_G m r^2       = X_H + X_R + X_P
  (m + m_y) v_dot + x_G m r_dot + (m + m_x) u r     = Y_H + Y_R
  (I_zG + x_G^2 m + J_z) r_dot + x_G m (v_dot + u r) = N_H + N_R

Hull: X_H = 1/2 rho L d U^2 (-R_0' + X_vv' v'^2 + X_vr' v' r' + X_rr' r'^2 + X_vvvv' v'^4);
Y_H, N_H (N_H with L^2) the cubic polynomials in v', r' of the standard method.
Propeller: beta_P = beta - x_P' r', 1 - w_P = (1 - w_P0) [1 + (1 - exp(-C_1 |beta_P|))(C_2 - 1)]
(C_1 = 2.0, C_2 = 1.6 for beta_P > 0, 1.1 otherwise), J_P = u (1 - w_P) / (n_P D_P),
K_T = k_0 + k_1 J_P + k_2 J_P^2, X_P = (1 - t_P) rho n_P^2 D_P^4 K_T.
Rudder: u_R = eps u (1 - w_P) sqrt(eta (1 + kappa (sqrt(1 + 8 K_T / (pi J_P^2)) - 1))^2 + 1 - eta),
eta = D_P / H_R; v_R = U gamma_R beta_R, beta_R = beta - l_R' r'; alpha_R = delta - atan2(v_R,
u_R); F_N = 1/2 rho A_R (u_R^2 + v_R^2) f_alpha sin alpha_R; X_R = -(1 - t_R) F_N sin delta,
Y_R = -(1 + a_H) F_N cos delta, N_R = -(x_R + a_H x_H) F_N cos delta.

Sign: MMG's rudder angle is already the project's (positive delta gives a negative side force
and a positive yaw moment: the ship turns to starboard). No sign change.

States, inputs and outputs are those of the surface-vessel interface (as the tanker): shaft
speed in rpm (n_P in rev/s inside). The shaft follows its command with a first-order lag
(``shaft_time_constant``, assumed: the standard method has no shaft dynamics). The start value of
``shaft_speed_command`` is the self-propulsion point for the approach speed: the shaft speed at
which X = 0 in straight running at 1.179 m/s, solved here (not a test's value).

Validity: ahead motion (u > 0: the drift angle and the rudder inflow divide by u, so a start
from given velocities needs initial_surge_speed > 0); the standard method is a deep-water model,
so water shallower than ``minimum_water_depth`` (h/d = 4 by default) is refused rather than
silently treated as deep.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .actuators import rudder_rate, shaft_acceleration
from .base import (SHIP, ConfigurationError, Plant, PlantDomainError, floats, parameter,
                   require_positive)
from .surface import (SURFACE_DERIVED, SURFACE_INITIAL_CONDITIONS, SURFACE_STATES, bisect_root,
                      speed_output, straight_running, surface_inputs)

DEG = math.pi / 180.0
APPROACH_SPEED = 1.179  # m/s, Fn 0.142 (SIMMAN 2008 KVLCC2 model)
# Astern over ahead bollard thrust at the same |n| (assumed; the astern branch of mmg_forces).
ASTERN_BOLLARD_THRUST_RATIO = 2.0 / 3.0


@dataclass(frozen=True)
class KVLCC2Parameters:
    """The KVLCC2 7 m model parameter set of the MMG standard method (primes: non-dimensional
    with 1/2 rho L d U^2, 1/2 rho L^2 d U^2, 1/2 rho L^2 d and 1/2 rho L^4 d)."""

    length: float = parameter(7.00, "m", "length between perpendiculars L_pp")
    beam: float = parameter(1.27, "m", "beam B")
    draft: float = parameter(0.46, "m", "draft d")
    displacement: float = parameter(3.27, "m3", "displacement volume")
    water_density: float = parameter(1025.0, "kg/m3", "water density rho")
    centre_of_gravity: float = parameter(0.25, "m", "x_G, forward of midship")
    yaw_radius_of_gyration: float = parameter(0.25, "1", "k_zz / L_pp")
    minimum_water_depth: float = parameter(1.84, "m", "shallowest water the deep-water model "
                                           "accepts (h/d = 4)")
    rudder_limit: float = parameter(35.0 * DEG, "rad", "rudder angle limit", exposed=True)
    rudder_rate_limit: float = parameter(15.68 * DEG, "rad/s", "rudder rate limit (model scale)",
                                         exposed=True)
    rudder_time_constant: float = parameter(0.1, "s", "rudder servo lag (assumed; the rate "
                                            "limit dominates)")
    shaft_speed_limit: float = parameter(1500.0, "rpm", "maximum shaft speed (assumed)",
                                         exposed=True)
    shaft_time_constant: float = parameter(1.0, "s", "shaft speed time constant (assumed)")
    propeller_diameter: float = parameter(0.216, "m", "D_P")
    rudder_height: float = parameter(0.345, "m", "H_R")
    rudder_area: float = parameter(0.0539, "m2", "A_R")
    t_P: float = parameter(0.220, "1", "thrust deduction factor")
    w_P0: float = parameter(0.40, "1", "wake fraction at the propeller in straight running")
    wake_C1: float = parameter(2.0, "1", "wake coefficient C_1")
    wake_C2_plus: float = parameter(1.6, "1", "wake coefficient C_2 for beta_P > 0")
    wake_C2_minus: float = parameter(1.1, "1", "wake coefficient C_2 for beta_P <= 0")
    x_P: float = parameter(-0.48, "1", "propeller position x_P' / L")
    k0: float = parameter(0.2931, "1", "K_T polynomial k_0")
    k1: float = parameter(-0.2753, "1", "K_T polynomial k_1")
    k2: float = parameter(-0.1385, "1", "K_T polynomial k_2")
    m_x: float = parameter(0.022, "1", "surge added mass m_x'")
    m_y: float = parameter(0.223, "1", "sway added mass m_y'")
    J_z: float = parameter(0.011, "1", "yaw added moment of inertia J_z'")
    t_R: float = parameter(0.387, "1", "steering resistance deduction factor")
    x_R: float = parameter(-0.500, "1", "rudder position x_R' / L")
    a_H: float = parameter(0.312, "1", "rudder force increase factor")
    x_H: float = parameter(-0.464, "1", "position of the additional lateral force x_H' / L")
    gamma_R_minus: float = parameter(0.395, "1", "flow straightening coefficient, beta_R < 0")
    gamma_R_plus: float = parameter(0.640, "1", "flow straightening coefficient, beta_R > 0")
    l_R: float = parameter(-0.710, "1", "effective rudder position l_R' / L")
    epsilon: float = parameter(1.09, "1", "wake ratio rudder / propeller")
    kappa: float = parameter(0.50, "1", "propeller slipstream correction")
    f_alpha: float = parameter(2.747, "1", "rudder lift gradient coefficient")
    R_0: float = parameter(0.022, "1", "straight-running resistance R_0'")
    X_vv: float = parameter(-0.040, "1", "X_vv'")
    X_vr: float = parameter(0.002, "1", "X_vr'")
    X_rr: float = parameter(0.011, "1", "X_rr'")
    X_vvvv: float = parameter(0.771, "1", "X_vvvv'")
    Y_v: float = parameter(-0.315, "1", "Y_v'")
    Y_r: float = parameter(0.083, "1", "Y_r'")
    Y_vvv: float = parameter(-1.607, "1", "Y_vvv'")
    Y_vvr: float = parameter(0.379, "1", "Y_vvr'")
    Y_vrr: float = parameter(-0.391, "1", "Y_vrr'")
    Y_rrr: float = parameter(0.008, "1", "Y_rrr'")
    N_v: float = parameter(-0.137, "1", "N_v'")
    N_r: float = parameter(-0.049, "1", "N_r'")
    N_vvv: float = parameter(-0.030, "1", "N_vvv'")
    N_vvr: float = parameter(-0.294, "1", "N_vvr'")
    N_vrr: float = parameter(0.055, "1", "N_vrr'")
    N_rrr: float = parameter(-0.013, "1", "N_rrr'")

    def validate(self) -> None:
        """Raise :class:`ConfigurationError` for settings no ship can have."""
        require_positive(self, ("length", "beam", "draft", "displacement", "water_density",
                                "yaw_radius_of_gyration", "rudder_limit", "rudder_rate_limit",
                                "rudder_time_constant", "shaft_speed_limit",
                                "shaft_time_constant", "propeller_diameter", "rudder_height",
                                "rudder_area"), "kvlcc2")
        if self.rudder_limit > 90.0 * DEG:
            raise ConfigurationError(f"rudder_limit must be at most pi/2 rad (90 deg), got "
                                     f"{self.rudder_limit} rad")
        if not self.minimum_water_depth > self.draft:
            raise ConfigurationError(f"minimum_water_depth ({self.minimum_water_depth} m) must "
                                     f"exceed the draft ({self.draft} m)")

    @property
    def mass(self) -> float:
        """m = rho * displacement [kg]."""
        return self.water_density * self.displacement


def _check_depth(water_depth: float, p: KVLCC2Parameters) -> None:
    if not (water_depth > p.minimum_water_depth and math.isfinite(water_depth)):
        raise PlantDomainError(
            f"water_depth = {water_depth} m: the KVLCC2 MMG model is a deep-water model and "
            f"needs a finite depth greater than {p.minimum_water_depth} m (h/d = "
            f"{p.minimum_water_depth / p.draft:g})")


def inertia(p: KVLCC2Parameters) -> tuple[float, float, float, float]:
    """(m + m_x, m + m_y, x_G m, I_zG + x_G^2 m + J_z) in kg and kg m^2."""
    m, L, d, rho = p.mass, p.length, p.draft, p.water_density
    half = 0.5 * rho * L * L * d
    inertia_zg = m * (p.yaw_radius_of_gyration * L) ** 2
    return (m + p.m_x * half, m + p.m_y * half, p.centre_of_gravity * m,
            inertia_zg + p.centre_of_gravity ** 2 * m + p.J_z * half * L * L)


def mmg_forces(u: float, v: float, r: float, rudder_angle: float, shaft_speed: float,
               p: KVLCC2Parameters) -> tuple[float, float, float]:
    """Hull + propeller + rudder forces X, Y [N] and yaw moment N [N m] about midship.

    ``v`` is the midship sway velocity [m/s], ``shaft_speed`` in rpm, rudder angle in rad.

    A negative shaft speed (astern, with the model still moving ahead: the second quadrant of
    the propeller's four-quadrant diagram) is outside the standard method, whose K_T polynomial
    is an open-water fit for n > 0. There the thrust is written in the four-quadrant form of the
    Wageningen B-series data (van Lammeren, van Manen and Oosterveld, Trans. SNAME 77, 1969):
    T = C_T*(beta) pi/8 rho D^2 (V_A^2 + (0.7 pi n D)^2), beta = atan2(V_A, 0.7 pi n D) in
    (pi/2, pi), V_A = u (1 - w_P). Assumed: C_T* varies linearly in beta across the quadrant,
    from the stopped propeller (beta = pi/2: 8 k_2 / pi, the K_T polynomial's value at n = 0, so
    the thrust is continuous at n = 0) to the astern bollard point (beta = pi: an astern bollard
    thrust of :data:`ASTERN_BOLLARD_THRUST_RATIO` times the ahead one, rho n^2 D^4 k_0, the
    order that four-quadrant data of fixed-pitch propellers show). Wake fraction and thrust
    deduction are kept as ahead (assumed), and the propeller gives the rudder no slipstream
    acceleration: its inflow stays that of a stopped propeller (a reversed propeller slows that
    flow further, which this approximation leaves out). Nothing changes for n >= 0.
    """
    if not u > 0.0:
        raise PlantDomainError(f"surge speed u = {u} m/s: the KVLCC2 MMG model is valid for "
                               "ahead motion only (u > 0)")
    L, d, rho = p.length, p.draft, p.water_density
    n = shaft_speed / 60.0
    speed = math.hypot(u, v)
    beta = math.atan2(-v, u)
    v_p, r_p = v / speed, r * L / speed
    dynamic = 0.5 * rho * L * d * speed * speed
    x_hull = dynamic * (-p.R_0 + p.X_vv * v_p ** 2 + p.X_vr * v_p * r_p + p.X_rr * r_p ** 2
                        + p.X_vvvv * v_p ** 4)
    y_hull = dynamic * (p.Y_v * v_p + p.Y_r * r_p + p.Y_vvv * v_p ** 3 + p.Y_vvr * v_p ** 2 * r_p
                        + p.Y_vrr * v_p * r_p ** 2 + p.Y_rrr * r_p ** 3)
    n_hull = dynamic * L * (p.N_v * v_p + p.N_r * r_p + p.N_vvv * v_p ** 3
                            + p.N_vvr * v_p ** 2 * r_p + p.N_vrr * v_p * r_p ** 2
                            + p.N_rrr * r_p ** 3)
    # Propeller: wake in oblique flow, thrust from the open-water K_T polynomial.
    beta_p = beta - p.x_P * r_p
    c2 = p.wake_C2_plus if beta_p > 0.0 else p.wake_C2_minus
    wake_factor = (1.0 - p.w_P0) * (1.0 + (1.0 - math.exp(-p.wake_C1 * abs(beta_p))) * (c2 - 1.0))
    axial = u * wake_factor  # u (1 - w_P)
    diameter = p.propeller_diameter
    n_d = n * diameter
    if n >= 0.0:
        advance_inverse = n_d / axial  # 1 / J_P, finite at n = 0
        thrust = rho * diameter ** 2 * (p.k0 * n_d ** 2 + p.k1 * n_d * axial + p.k2 * axial ** 2)
        slipstream = 8.0 / math.pi * (p.k0 * advance_inverse ** 2 + p.k1 * advance_inverse
                                      + p.k2)
    else:  # second quadrant (astern shaft, ahead motion): see the docstring
        tip = 0.7 * math.pi * n_d
        pitch_angle = math.atan2(axial, tip)  # in (pi/2, pi)
        locked = 8.0 / math.pi * p.k2
        bollard = -ASTERN_BOLLARD_THRUST_RATIO * 8.0 * p.k0 / (math.pi * (0.7 * math.pi) ** 2)
        c_t = locked + (bollard - locked) * (pitch_angle - 0.5 * math.pi) / (0.5 * math.pi)
        thrust = c_t * math.pi / 8.0 * rho * diameter ** 2 * (axial * axial + tip * tip)
        slipstream = locked  # the rudder inflow of a stopped propeller: no acceleration
    x_propeller = (1.0 - p.t_P) * thrust  # thrust = rho n^2 D^4 K_T(J_P)
    # Rudder: effective inflow (propeller slipstream, flow straightening) and normal force.
    eta = diameter / p.rudder_height
    u_r = p.epsilon * axial * math.sqrt(
        eta * (1.0 + p.kappa * (math.sqrt(max(1.0 + slipstream, 0.0)) - 1.0)) ** 2 + 1.0 - eta)
    beta_r = beta - p.l_R * r_p
    v_r = speed * (p.gamma_R_minus if beta_r < 0.0 else p.gamma_R_plus) * beta_r
    alpha_r = rudder_angle - math.atan2(v_r, u_r)
    normal = 0.5 * rho * p.rudder_area * (u_r * u_r + v_r * v_r) * p.f_alpha * math.sin(alpha_r)
    x_rudder = -(1.0 - p.t_R) * normal * math.sin(rudder_angle)
    y_rudder = -(1.0 + p.a_H) * normal * math.cos(rudder_angle)
    n_rudder = -(p.x_R + p.a_H * p.x_H) * L * normal * math.cos(rudder_angle)
    return x_hull + x_propeller + x_rudder, y_hull + y_rudder, n_hull + n_rudder


def motion_rates(u: float, v: float, r: float, psi: float, forces, p: KVLCC2Parameters
                 ) -> list[float]:
    """Rates of u, v, r (the equations of motion of the module docstring) and of x, y, psi
    under the total external forces ``forces`` = (X [N], Y [N], N [N m]) about midship."""
    x_force, y_force, n_moment = forces
    m_surge, m_sway, coupling, m_yaw = inertia(p)
    surge_rhs = x_force + m_sway * v * r + coupling * r * r
    sway_rhs = y_force - m_surge * u * r
    yaw_rhs = n_moment - coupling * u * r
    determinant = m_sway * m_yaw - coupling * coupling
    v_dot = (sway_rhs * m_yaw - coupling * yaw_rhs) / determinant
    r_dot = (yaw_rhs - coupling * v_dot) / m_yaw
    cos_psi, sin_psi = math.cos(psi), math.sin(psi)
    return [surge_rhs / m_surge, v_dot, r_dot,
            u * cos_psi - v * sin_psi, u * sin_psi + v * cos_psi, r]


def derivatives(state: np.ndarray, inputs: np.ndarray, p: KVLCC2Parameters) -> np.ndarray:
    """Rate of [u, v, r, x, y, psi, rudder_angle, shaft_speed] for held inputs (SI, rpm/s)."""
    u, v, r, _x, _y, psi, rudder_angle, shaft_speed = floats(state)
    rudder_command, shaft_speed_command, water_depth = floats(inputs)
    _check_depth(water_depth, p)
    return np.array(motion_rates(u, v, r, psi, mmg_forces(u, v, r, rudder_angle, shaft_speed, p),
                                 p) + [
        rudder_rate(rudder_command, rudder_angle, p.rudder_limit, p.rudder_rate_limit,
                    p.rudder_time_constant),
        shaft_acceleration(shaft_speed_command, shaft_speed, p.shaft_speed_limit,
                           p.shaft_time_constant)])


def hydrodynamic_forces(kinematics, rudder_angle: float, shaft_speed: float, water_depth: float,
                        p: KVLCC2Parameters) -> tuple[float, float, float]:
    """Hull, rudder and propeller forces X, Y [N] and yaw moment N [N m] about midship for
    prescribed motion ``kinematics`` = (u, v, r, u_dot, v_dot, r_dot) (a captive test), added
    mass included: X = X_H + X_R + X_P - m_x u_dot + m_y v r, Y = Y_H + Y_R - m_y v_dot - m_x u r,
    N = N_H + N_R - J_z r_dot, so that m (u_dot - v r - x_G r^2) = X,
    m (v_dot + u r + x_G r_dot) = Y and (I_zG + x_G^2 m) r_dot + x_G m (v_dot + u r) = N hold for
    free motion."""
    u, v, r, u_dot, v_dot, r_dot = (float(k) for k in kinematics)
    _check_depth(water_depth, p)
    x_force, y_force, n_moment = mmg_forces(u, v, r, rudder_angle, shaft_speed, p)
    m_surge, m_sway, _coupling, m_yaw = inertia(p)
    added_x, added_y = m_surge - p.mass, m_sway - p.mass
    added_yaw = m_yaw - p.mass * ((p.yaw_radius_of_gyration * p.length) ** 2
                                  + p.centre_of_gravity ** 2)
    return (x_force - added_x * u_dot + added_y * v * r,
            y_force - added_y * v_dot - added_x * u * r,
            n_moment - added_yaw * r_dot)


def straight_line_speed(shaft_speed: float, water_depth: float, p: KVLCC2Parameters) -> float:
    """Surge speed u [m/s] at which X = 0 in straight running (v = r = 0, rudder amidships)."""
    _check_depth(water_depth, p)
    return bisect_root(lambda u: mmg_forces(u, 0.0, 0.0, 0.0, shaft_speed, p)[0], 1e-6, 100.0,
                       "no straight-line equilibrium below 100 m/s")


def self_propulsion_shaft_speed(speed: float, p: KVLCC2Parameters) -> float:
    """Shaft speed [rpm] at which X = 0 in straight running at ``speed`` [m/s]."""
    return bisect_root(lambda rpm: -mmg_forces(speed, 0.0, 0.0, 0.0, rpm, p)[0], 0.0,
                       p.shaft_speed_limit, f"the shaft speed limit cannot propel the model at "
                       f"{speed} m/s")


check_inputs, initial_state = straight_running(_check_depth, straight_line_speed,
                                               "the KVLCC2 MMG model")


DEFAULT_PARAMETERS = KVLCC2Parameters()

KVLCC2 = Plant(
    name="kvlcc2",
    kind=SHIP,
    title="KVLCC2 7 m model, MMG standard method (Yasukawa & Yoshimura 2015)",
    description=__doc__.strip().split("\n")[0],
    sources=(
        "H. Yasukawa and Y. Yoshimura, Introduction of MMG standard method for ship maneuvering "
        "predictions, J. Mar. Sci. Technol. 20 (2015) 37-52, doi 10.1007/s00773-014-0293-y",
        "SIMMAN 2008 KVLCC2 model particulars (rudder rate, approach speed 1.179 m/s)",
    ),
    states=SURFACE_STATES,
    inputs=surface_inputs(
        shaft_start=self_propulsion_shaft_speed(APPROACH_SPEED, DEFAULT_PARAMETERS),
        shaft_limit=DEFAULT_PARAMETERS.shaft_speed_limit,
        minimum_depth=DEFAULT_PARAMETERS.minimum_water_depth, deep_water=1000.0),
    derived=SURFACE_DERIVED,
    initial_conditions=SURFACE_INITIAL_CONDITIONS,
    default_parameters=DEFAULT_PARAMETERS,
    derivatives=derivatives,
    initial_state=initial_state,
    derived_outputs=speed_output,
    check_inputs=check_inputs,
    hydrodynamic_forces=hydrodynamic_forces,
    yaw_sway_coefficients=("N_v",),
)
