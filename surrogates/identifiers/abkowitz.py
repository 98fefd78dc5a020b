"""``abkowitz``: a sparse regression on a generic library of ship manoeuvring terms.

The surge, sway and yaw accelerations of a rudder- and shaft-driven ship, in the prime system
the ship layout gives (:class:`surrogates.vehicles.SurfaceShip`: v' = v/U, r' = rL/U, rudder
angle delta, n' = nL/(60 U), z = T/(h - T); targets u_dot L/U^2, v_dot L/U^2, r_dot L^2/U^2), as
polynomials in the style of Abkowitz (1964): every monomial up to third order in v', r' and
delta; the hull's lift at the surge speed u'v', u'r' (u' = u/U = sqrt(1 - v'^2): with the
U-based prime system the classical Y_uv u v and Y_ur u r are not polynomials in v'); the
propeller-loading terms n', n'^2, u'n' (thrust) and their products with delta; the slipstream
terms n'^2 and u'n' times delta^2, delta^3, v' delta and r' delta (the rudder sees the propeller
race), and times beta delta and |beta| beta |delta| with the drift angle beta = asin(v') (the
rudder's inflow angle; Inoue et al. 1981, the MMG standard's beta_R); astern thrust n'|n'| (alone
and times delta); the second-order modulus (cross-flow drag) terms |v'|v', |v'|r', v'|r'|,
|r'|r', alone, times delta, and times n'^2 or u'n' and |delta| (the rudder in the race at a drift
angle; Norrbin 1970, Fedyaevsky and Sobolev 1964); the propeller-race terms ``RACE``: n' times
the v', r' polynomial (orders 1 to 3) and the single-screw asymmetry |v'|, |r'|, n'|v'|, n'|r'|,
n'|delta|, the stern-flow terms ``STERN_FLOW`` (the propeller's wake and the rudder's inflow
angle at the drift angles aft, the rudder's force to fifth order in delta) and the slipstream
terms ``LOADED_INFLOW`` (the rudder's inflow speed in the propeller's race, q = sqrt(u'^2 +
(n'/k)^2), the knee k searched as the depth breakpoint is), all in deep-water form; each term
but these also times the depth factors
``depth_terms``, products of z and of t = T/h = z/(1 + z) (default z, z^2, t, t^2: z grows
without bound as the keel nears the bottom, t stays in [0, 1)); with wind inputs, the
quasi-steady wind features (U_A/U)^2 cos gamma_A, sin gamma_A and sin 2 gamma_A (wc1, ws1, ws2;
gamma_A the apparent wind angle) in every equation. One library for every ship: nothing in it
belongs to one plant. u' alone (and times delta) is left out: a function of v' that the v'
polynomial already spans.

Shallow water, where the data span depths (z varying by ``DEPTH_SPREAD`` or more):
- added mass: each equation is m_j(z) a_j = F_j with m_j(z) = 1 + mu_j z (the generalised mass
  grows as the keel nears the bottom; Clarke 1983, Vantorre 2003): fitted as the regression
  a_j = F_j - mu_j z a_j, linear in the unknowns, and the model predicts a_j = F_j/(1 + mu_j z).
  A fitted mu_j < 0 (a mass that falls in shallow water) is refused and the equation refitted
  without it. Polynomials in z and t cannot span 1/(1 + mu z) for an unknown mu.
- a depth breakpoint: shallow-water derivatives that set in below a depth (the hull's sway and
  yaw damping growing once h/T falls below 2 to 3) make the forces a kinked function of depth;
  the hinge s = max(z - z_s, 0) times the hull's first-order and modulus terms, with z_s where
  the library with the hinge fits best by least squares (a grid of the data's depths, refined),
  kept only when it lowers the cross-validated error (``depth_breakpoint``: "auto", a fixed z_s,
  or None).

The breakpoint is kept only where it lowers the summed cross-validated error of the three
equations by ``PARSIMONY`` (10 %); the slipstream terms, on a simulated plant's exact
accelerations wherever a knee is found (the physics of every propeller-driven rudder), on
measured data by the same rule; and each equation keeps each of two families, the large-drift
terms (u'v', u'r' and the drift-angle rudder terms, which differ from the polynomial's at third
order in v') and the propeller-race and stern-flow terms, only where leaving it out raises its
own by as much (one refit without each family; a fit without both where an equation keeps
neither, and where that fit is worse by as much than the full one, the equation keeps one
family: the large-drift terms unless the other alone fits better by as much, the two overlap):
exact accelerations of a simulated plant resolve them; on noisy trial recordings they resolve
only as far as the ridge (below) damps the noise along their near-collinear combinations, and
beyond that they only add variance.

Recorded trials (``test_function``, default "auto"): the regression's rows are the weak form of
:mod:`surrogates.weak_form` (each equation tested against a smooth test function, integrated by
parts: no derivative of noisy velocities) instead of per-sample accelerations; the depth
breakpoint is then not searched and the added mass not fitted (both need single samples).

Term selection: sequentially thresholded least squares (STLSQ, Brunton et al. 2016; the wind
and added-mass terms always kept: small in one-step error beside the hull's, but a steady force
or a factor on every force that a free run integrates) per equation on columns scaled to unit
RMS, with a small ridge for near-collinear columns (u'n' and n'; a column is left out only as a
combination of earlier ones to 1e-7 of its squared norm, 1e-9 on exact data, see
``COLLINEAR``); the threshold per equation is
the one of a grid with the lowest mean squared error over folds of the data held out in turn,
each fold ``CV_CHUNKS`` contiguous chunks taken in turn along the rows (the training segments in
order): a recipe or a trial campaign sweeps depth, speed and rudder along its record, so a fold
of one contiguous block holds conditions no other fold has, and its error is the library's
extrapolation, where the fitted model is flown inside the envelope; interleaved chunks spread
each fold over the record, each chunk still longer than a manoeuvre's response (about 480 s of
the main job's 24,000 training samples), so that neighbouring samples across a fold's edge are few.
On a simulated plant's exact accelerations the threshold is the grid's least instead (default
0: every term the data tell apart): there is no noise for a term to fit, and a dropped term's
held-out error is its true part of the force extrapolated between folds, which does not rank
how the missing force accumulates in a free run (a course-unstable ship's yaw integrates a
small error in N_r into a large one in heading); the free runs over draws of the data are in
``benchmarks/results/draws.json``.

The ridge (``ridge``, default "auto"; a number fixes it): on a simulated plant's exact
accelerations chosen per equation by the same cross-validation among ``RIDGES_EXACT``, small
ridges against rounding on near-collinear columns: where the library spans the plant's forces
(the tanker's polynomial model) the least resolves the small differences between near-collinear
terms that are the signal; where it does not (KVLCC2's MMG rudder and propeller), the least lets
near-collinear terms take up the missing force with large opposite coefficients that extrapolate
badly, and the held-out error says so. Given validation runs, a fit whose free run over them
diverges is made again at the floor ``RIDGE_FLOOR``, the largest of ``RIDGES_EXACT`` (a member
of an ensemble on a few thousand samples may need it). On measured data the library's near-collinear
families (n', u'n' and the stern-flow terms) fit the recording's noise along their nearly
aliased combinations unless damped, and undamped the cross-validation judges a family by that
noise and leaves out the physics it holds (KVLCC2's rudder and stern flow), and what the smaller
library misses is taken up by the terms always kept (a wind moment that correlates with it in
the training runs). So the ridge is chosen too: with validation runs (the ``monitor``: free-run
error over whole held-out runs), the whole fit (searches, thresholds, families) is made at each
of ``RIDGE_CANDIDATES`` as at a fixed ridge and the candidate whose free run errs least is kept,
since the one-step rows rank fits of one conditioning but not how their errors accumulate over a
run; without them (or where every candidate diverges), per equation together with the threshold
by the same cross-validation over ``RIDGES``. The normal equations are formed once per block and
library (each equation's added-mass column borders them), and each fold's solutions are kept by
support, which STLSQ revisits across thresholds, so the whole search takes seconds; a general
package (pysindy) re-forms them at every iteration and reports no standard errors.

The coefficients are accelerations per unit term (force coefficients divided by the generalised
mass, coupled through it), named as in naval architecture: equation X, Y or N, then the term's
factors (v, r, delta, beta, u, n, q, |v|, |r|, |delta|, |beta|), then the depth factor (_z, _zz,
_t, _tt, _s), e.g. Y_v, N_r, Y_delta, Y_vvr, X_vv, Y_uv, N_nn_delta, Y_v_z, Y_|v|v, Y_uv_s,
N_nn_|beta|beta|delta|; the added-mass growth mu_j as X_udot_z, Y_vdot_z, N_rdot_z. Standard
errors are ordinary least-squares ones on the selected terms; successive samples are correlated,
so they are lower bounds.
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import cho_factor, cho_solve, solve_triangular

from vesselfmu.plants import ConfigurationError

from .base import Identifier, check_positive
from ..vehicles import NUMPY

# The prime-system inputs the library is written in (the ship layout's network inputs).
INPUTS = {"v": "v_over_U", "r": "r_L_over_U", "delta": "rudder_angle", "n": "n_L_over_U",
          "z": "depth_parameter"}
# The quasi-steady wind features, when the ship has wind inputs: (U_A/U)^2 cos gamma_A (wc1),
# sin gamma_A (ws1) and sin 2 gamma_A (ws2), gamma_A the apparent wind angle from the bow.
WIND_INPUTS = {"wc1": "wind_cos1_over_U2", "ws1": "wind_sin1_over_U2", "ws2": "wind_sin2_over_U2"}
EQUATIONS = ("X", "Y", "N")
MOTION = ("v", "r", "delta")
MODULUS = ("|v|", "|r|", "|delta|")  # |v'|, |r'|, |delta|
DRIFT = ("beta", "|beta|")  # the drift angle asin(v') and its modulus
# The generalised mass each equation's added-mass growth belongs to.
ACCELERATIONS = {"X": "udot", "Y": "vdot", "N": "rdot"}

DEPTH_FACTORS = ("z", "t")  # z = T/(h - T); t = T/h = z/(1 + z), bounded in [0, 1)
BREAKPOINT = "s"  # the hinge s = max(z - z_s, 0) below the depth breakpoint z_s
# The hull terms the breakpoint's hinge multiplies: first order and cross-flow drag.
HULL = (("v",), ("r",), ("u", "v"), ("u", "r"), ("|v|", "v"), ("|v|", "r"), ("|r|", "v"),
        ("|r|", "r"))
# Depth-dependent terms need data over a range of depths: z varying by at least this much (the
# tanker's z is 0.02 at 1000 m, 1 at h/T 2; a mass growth mu z below 0.1 mu is not resolvable).
DEPTH_SPREAD = 0.1
BREAKPOINT_CANDIDATES = 40
# Finer grids between the best candidate's neighbours: 40 points in two intervals each time,
# the third resolves z_s to about 1e-4 of the range.
REFINEMENTS = 3
# The slipstream knee's grid (geometric over the data's n'/u' and beyond), refined twice on half
# as many points: the fit varies slowly with the knee.
KNEE_CANDIDATES, KNEE_REFINEMENTS = 12, 2
# The ridge of ``ridge="auto"``, times the mean diagonal of the unit-RMS Gram matrix: searched
# per equation together with the STLSQ threshold on measured data, from the floor (a guard
# against rounding on near-collinear columns) up: the library's near-collinear families fit
# the noise of a recording along their nearly aliased combinations unless damped, and a
# ridge chosen by the cross-validation that chooses the threshold damps them just enough to
# keep what the data resolve. On exact data the floor only. Every second decade: each ridge is
# a whole selection more to cross-validate.
RIDGE_FLOOR = 1e-9
RIDGES = (RIDGE_FLOOR, 1e-6, 1e-4, 1e-2)
# On exact data (module docstring): every decade from about 1e3 times the rounding of the
# unit-RMS normal equations (the Cholesky factor keeps six digits at 1e-13) to the floor.
RIDGES_EXACT = (1e-13, 1e-12, 1e-11, 1e-10, RIDGE_FLOOR)
# Where validation runs are given, the ridges of the whole fits tried by the free run instead:
# the threshold's cross-validation on one-step rows ranks libraries of one conditioning, not how
# their errors accumulate in a free run.
RIDGE_CANDIDATES = (RIDGE_FLOOR, 1e-5, 1e-4, 1e-3)
# A family of terms (the breakpoint's hinge, over the three equations; large drift and the
# propeller race, per equation) is kept only where it lowers the cross-validated error to this
# fraction of the library's without it.
PARSIMONY = 0.9
# Contiguous chunks per cross-validation fold (module docstring); fewer where a chunk would hold
# fewer than CV_CHUNK_ROWS rows.
CV_CHUNKS, CV_CHUNK_ROWS = 10, 20


# The propeller race at drift and in a turn: n' times the hull's motion polynomial in v', r'
# (orders 1-3; the rudder's inflow speed grows with the propeller loading, so does its share of
# every hull derivative: the Y_v eta-type terms of Strom-Tejsen and Chislett 1966), and the
# asymmetry of a single-screw ship (flow straightening at the rudder differs by side: the MMG
# standard's gamma_R for beta_R < 0 and > 0), |v'|, |r'|, n'|v'|, n'|r'|, n'|delta|.
RACE = tuple(("n",) + combo for order in range(1, 4)
             for combo in itertools.combinations_with_replacement(("v", "r"), order)) + (
    ("|v|",), ("|r|",), ("n", "|v|"), ("n", "|r|"), ("n", "|delta|"))
# Stations aft of midship (x' in ship lengths), the same for every ship: the stern, where the
# propeller and rudder sit (the aft perpendicular, -1/2), and twice as far aft, the effective
# position of the rudder's inflow angle (the MMG standard's l_R', -0.71 for KVLCC2, lies between;
# the fit combines the two kinks). Positions, not fitted values.
STERN = -0.5
RUDDER_INFLOW = -1.0
STATIONS = {"bs": STERN, "bR": RUDDER_INFLOW}  # the drift angle there: asin(v') + x' r'
STERN_DRIFT = tuple(f for name in STATIONS for f in (name, f"|{name}|"))  # and their moduli
# The flow at the stern (Yasukawa and Yoshimura 2015's structure, in generic terms): the
# propeller's wake fraction changes with the drift angle at the stern beta_s, with a different
# slope to each side, and the rudder's inflow angle with the drift angle further aft beta_R,
# with a different flow straightening to each side. The rudder's normal force goes as its inflow
# speed squared (u'^2, n'^2, u'n': the race of a loaded propeller) times the rudder angle
# (delta to delta^5, for sin delta cos delta up to hard over), and its inflow-angle part as the
# inflow speed (u', n', n'^2, u'n') times beta, r', |beta_s| and |beta_R| (times 1, delta,
# delta^2); every one of these alone and times beta_s and |beta_s| (the wake).
WAKE = ((), ("bs",), ("|bs|",))
_SPEED_SQUARED = tuple(speed + ("delta",) * power for speed in (("u", "u"), ("n", "n"), ("u", "n"))
                       for power in range(1, 6))


def _inflow_angle(speeds) -> tuple:
    return tuple(speed + (angle,) + ("delta",) * power for speed in speeds
                 for angle in ("beta", "r", "|bs|", "|bR|") for power in (0, 1, 2))


STERN_FLOW = tuple(term + wake for wake in WAKE for term in _SPEED_SQUARED + _inflow_angle(
    (("u",), ("n",), ("n", "n"), ("u", "n"))))
# The rudder's inflow speed in a loaded propeller's slipstream (the MMG standard's u_R, Yasukawa
# and Yoshimura 2015, in generic terms): the slipstream's speed is the square root of the inflow
# squared plus the thrust loading, u_P sqrt(1 + 8 K_T / (pi J^2)); with K_T taken as constant,
# in the prime system q = sqrt(u'^2 + (n'/k)^2), k the knee (the ratio n'/u' at which the
# loading's speed-up equals the inflow; it holds the wake, the diameter over the length and
# K_T, so it belongs to the ship and is searched, as the depth breakpoint is). The rudder sees
# a mix of race and free stream (eta < 1: the race covers part of its height, and a slipstream
# contraction kappa): its speed is close to a combination of u' and q, and its square holds
# u' q beside u'^2 and q^2 = u'^2 + (n'/k)^2 (which STERN_FLOW's polynomials span). The
# slipstream terms ``LOADED_INFLOW``, beside STERN_FLOW's: u' q times delta to delta^5, q times
# the inflow angles (times 1, delta, delta^2), each alone and times the wake's.
SLIPSTREAM = "q"
_LOADED = tuple(("u", SLIPSTREAM) + ("delta",) * power for power in range(1, 6)) + _inflow_angle(
    ((SLIPSTREAM,),))
LOADED_INFLOW = tuple(term + wake for wake in WAKE for term in _LOADED)
# The knee is searched with the slipstream's first terms alone: the normal force's u' q delta,
# u' q delta^3 and the inflow angle's q beta, q r' (the fit varies slowly with the knee).
KNEE_TERMS = (("u", SLIPSTREAM, "delta"), ("u", SLIPSTREAM, "delta", "delta", "delta"),
              (SLIPSTREAM, "beta"), (SLIPSTREAM, "r"))


def term_library(depth_terms=("z", "zz", "t", "tt"), wind: bool = False,
                 breakpoint: bool = False, drift: bool = True,
                 race: bool = False, loaded_inflow: bool = False) -> tuple[tuple[str, ...], ...]:
    """The terms as tuples of factors (the empty tuple is the constant), depth factor last;
    with ``wind`` the three wind features, alone (the wind acts above the water: no depth
    factor); with ``breakpoint`` the hull terms times the hinge s; with ``drift`` the
    large-drift terms (u'v', u'r' and the drift-angle rudder terms), which differ from the
    polynomial's at third order in v' only; with ``race`` the :data:`RACE` and
    :data:`STERN_FLOW` terms (in deep-water form: no depth factor), and with ``loaded_inflow``
    the :data:`LOADED_INFLOW` terms beside them."""
    motion = [combo for order in range(4)
              for combo in itertools.combinations_with_replacement(MOTION, order)]
    hull_speed = [("u", "v"), ("u", "r")] if drift else []
    loading = [("n",), ("n", "n"), ("u", "n")]
    propulsion = loading + [p + ("delta",) for p in loading]
    rudder = [("delta", "delta"), ("delta", "delta", "delta"), ("v", "delta"), ("r", "delta")]
    if drift:
        rudder += [("beta", "delta"), ("|beta|", "beta", "|delta|")]
    slipstream = [p + extra for p in (("n", "n"), ("u", "n")) for extra in rudder]
    # Second-order modulus terms (cross-flow drag: |v|v, |v|r, v|r|, |r|r), alone, with the
    # rudder, and with the propeller loading and |delta| (the rudder in the slipstream at drift).
    modulus = [("|v|", "v"), ("|v|", "r"), ("|r|", "v"), ("|r|", "r")]
    modulus_terms = (modulus + [m + ("delta",) for m in modulus]
                     + [p + m + ("|delta|",) for p in (("n", "n"), ("u", "n")) for m in modulus])
    # Astern: thrust goes as n|n| (with delta: the rudder in the reversed race); identical to
    # n^2 where the shaft never reverses, and then left out as aliased.
    astern = [("|n|", "n"), ("|n|", "n", "delta")]
    base = motion + hull_speed + propulsion + slipstream + modulus_terms + astern
    terms = tuple(term + depth for depth in [()] + [tuple(d) for d in depth_terms]
                  for term in base)
    if race:  # the stern-flow terms that the terms before already hold are left out
        stern = RACE + STERN_FLOW + (LOADED_INFLOW if loaded_inflow else ())
        terms += tuple(dict.fromkeys(term for term in stern if term not in terms))
    if breakpoint:
        terms += tuple(term + (BREAKPOINT,) for term in HULL)
    return terms + (tuple((name,) for name in WIND_INPUTS) if wind else ())


def term_name(equation: str, term: tuple[str, ...]) -> str:
    """Y_vvr, N_delta, X_0 (the constant), Y_v_z, Y_uv, X_nn_delta_zz, Y_uv_s ..."""
    depth = [f for f in term if f in DEPTH_FACTORS + (BREAKPOINT,)]
    factors = [f for f in term if f not in DEPTH_FACTORS + (BREAKPOINT,)]
    kinematic = MOTION + MODULUS + DRIFT + STERN_DRIFT
    motion = "".join(f for f in factors if f in kinematic)
    loading = "".join(f for f in factors if f not in kinematic)
    body = (loading + motion if loading == "u"
            else "_".join(p for p in (loading, motion) if p) or "0")
    return f"{equation}_{body}" + (f"_{''.join(depth)}" if depth else "")


ATAN_TERMS = 12  # of the arctangent's series at |t| <= tan(pi/16): the last is below 1e-17


def drift_angle(ops, v):
    """The drift angle asin(v') [rad]: numpy's arcsin with numpy; on the other backends in
    arithmetic and square roots (ONNX runtimes have no double-precision Asin): asin x =
    2 atan(x / (1 + sqrt(1 - x^2))), the angle halved twice more by atan t = 2 atan(t / (1 +
    sqrt(1 + t^2))), then the arctangent's series at |t| <= tan(pi/16); accurate to a few units
    in the last place, as numpy's."""
    if ops is NUMPY:
        return np.arcsin(v)
    t = v / (ops.sqrt(ops.maximum(1.0 - v * v, 0.0)) + 1.0)
    for _ in range(2):
        t = t / (ops.sqrt(t * t + 1.0) + 1.0)
    square = t * t
    series = square * 0.0 + (-1.0) ** (ATAN_TERMS - 1) / (2 * ATAN_TERMS - 1)
    for k in range(ATAN_TERMS - 2, -1, -1):
        series = series * square + (-1.0) ** k / (2 * k + 1)
    return t * series * 8.0


class _BaseVariables(dict):
    """The library's base variables from the inputs ``x`` (ops backend: numpy, ONNX, torch),
    each formed when a term first asks for it (a free run's step, or an ONNX graph, holds only
    those of the selected terms)."""

    def __init__(self, ops, x, columns: dict, breakpoint: float | None = None,
                 knee: float | None = None):
        super().__init__()
        self.ops, self.x, self.indices = ops, x, columns
        self.breakpoint, self.knee = breakpoint, knee

    def __missing__(self, name: str):
        ops = self.ops
        if name in self.indices:
            index = self.indices[name]
            value = ops.columns(self.x, index, index + 1)
        elif name == "u":
            value = ops.sqrt(ops.maximum(1.0 - self["v"] * self["v"], 0.0))
        elif name == "beta":
            value = drift_angle(ops, ops.minimum(ops.maximum(self["v"], -1.0), 1.0))
        elif name in STATIONS:  # the drift angle at a station aft: asin(v') + x' r'
            value = self["beta"] + self["r"] * STATIONS[name]
        elif name.startswith("|"):  # |x| = max(x, -x): an operator every backend has
            inner = self[name[1:-1]]
            value = ops.maximum(inner, -inner)
        elif name == "t":
            value = self["z"] / (self["z"] + 1.0)
        elif name == BREAKPOINT and self.breakpoint is not None:
            value = ops.maximum(self["z"] - self.breakpoint, 0.0)
        elif name == SLIPSTREAM and self.knee is not None:  # sqrt(u'^2 + (n'/k)^2)
            value = ops.sqrt(self["u"] * self["u"] + self["n"] * self["n"] * self.knee ** -2)
        else:
            raise KeyError(name)
        self[name] = value
        return value


def library_columns(ops, x, columns: dict, terms, breakpoint: float | None = None,
                    knee: float | None = None) -> list:
    """One (N, 1) column per term, products built once per prefix (hinge at ``breakpoint``,
    slipstream knee ``knee``)."""
    base = _BaseVariables(ops, x, columns, breakpoint, knee)
    products = {}
    out = []
    for term in terms:
        if not term and () not in products:
            products[()] = base["v"] * 0.0 + 1.0
        for length in range(1, len(term) + 1):
            prefix = term[:length]
            if prefix not in products:
                factor = base[prefix[-1]]
                products[prefix] = factor if length == 1 else products[prefix[:-1]] * factor
        out.append(products[term])
    return out


@functools.lru_cache(maxsize=64)
def _gather_plan(terms: tuple) -> tuple[tuple, np.ndarray]:
    """The factors ``terms`` use, sorted, and the (terms, longest term) indices into them and a
    column of ones after them (the padding)."""
    factors = tuple(sorted({f for term in terms for f in term}))
    index = np.full((len(terms), max((len(t) for t in terms), default=0) or 1), len(factors))
    for row, term in enumerate(terms):
        index[row, :len(term)] = [factors.index(f) for f in term]
    return factors, index


# Up to this many rows, numpy evaluates the library as one gathered product (a free run's
# batch); a training set's columns are built one by one (the gathered table would hold every
# factor of every term).
GATHERED_ROWS = 256


def library_matrix(ops, x, columns: dict, terms, breakpoint: float | None = None,
                   knee: float | None = None):
    """The (N, terms) design of ``terms``: for a few rows with numpy one product over a gathered
    table of the base variables (the factors multiplied in the order of
    :func:`library_columns`, so the same numbers, in a fraction of the operations a free run's
    step pays per call); otherwise (and on ONNX, torch) the concatenated columns."""
    terms = tuple(terms)
    if ops is not NUMPY or len(x) > GATHERED_ROWS:
        parts = library_columns(ops, x, columns, terms, breakpoint, knee)
        return ops.concat(*parts) if len(parts) > 1 else parts[0]
    base = _BaseVariables(ops, x, columns, breakpoint, knee)
    factors, index = _gather_plan(terms)
    table = np.hstack([base[f] for f in factors] + [np.ones((len(x), 1))])
    return np.prod(table[:, index], axis=2)


# A column is left out as a combination of those before it when what is independent of them
# is below this fraction of its squared norm; on exact data (every equation's least-squares
# residual below EXACT_RESIDUAL of its mean square: a simulated plant's accelerations), the
# finer COLLINEAR_EXACT, because there the small differences between near-collinear terms (n'
# and u'n' differ at v'^2/2) are the signal, where on measurements they carry only noise.
COLLINEAR, COLLINEAR_EXACT, EXACT_RESIDUAL = 1e-7, 1e-9, 1e-4


def independent_columns(gram: np.ndarray, tolerance: float = COLLINEAR) -> np.ndarray:
    """Indices of the columns, in order, each of which is not (to ``tolerance`` of its norm) a
    combination of those kept before it (Cholesky of the Gram matrix, column by column)."""
    kept: list[int] = []
    factor = np.zeros((0, 0))
    for j in range(len(gram)):
        if gram[j, j] <= 0:
            continue
        if kept:
            g = gram[np.ix_(kept, [j])][:, 0]
            w = solve_triangular(factor, g, lower=True)
            residual = gram[j, j] - float(w @ w)
        else:
            w, residual = np.zeros(0), gram[j, j]
        if residual > tolerance * gram[j, j]:
            size = len(kept)
            grown = np.zeros((size + 1, size + 1))
            grown[:size, :size] = factor
            grown[size, :size] = w
            grown[size, size] = math.sqrt(residual)
            factor = grown
            kept.append(j)
    return np.array(kept, dtype=int)


def _unit_rms(values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``values`` (a column or columns) scaled to unit RMS per column (an all-zero column left
    as it is), and the scales."""
    rms = np.sqrt(np.mean(values ** 2, axis=0))
    rms = np.where(rms > 0, rms, 1.0)
    return values / rms, rms


def _bordered(columns, extra, target, gram, moment):
    """A block (columns, target, Gram, moment) with the column ``extra`` appended."""
    cross = columns.T @ extra
    return (np.hstack([columns, extra]), target,
            np.block([[gram, cross], [cross.T, extra.T @ extra]]),
            np.append(moment, float(extra[:, 0] @ target)))


@dataclass
class NormalEquations:
    """A library's normal equations, drawn from ``design``: its columns at unit RMS (``rms``
    the scales of all its terms) on the columns ``active`` the data tell apart, the Gram matrix
    of each of the design's folds of rows on those, and whether the data are
    exact."""

    design: "Design"
    normal: np.ndarray
    rms: np.ndarray
    grams: list
    active: np.ndarray
    exact: bool


@dataclass
class Design:
    """Every column the fit's libraries draw on, at unit RMS (``rms`` the scales), by term
    (``index``: term -> column), the targets at unit RMS, the Gram matrix of each fold of rows
    ``stretches`` (the cross-validation's, of interleaved chunks) and the columns' products
    with the targets: each column and product is formed once per fit, and a library's normal
    equations are a selection of them."""

    index: dict
    normal: np.ndarray
    rms: np.ndarray
    targets: np.ndarray
    target_rms: np.ndarray
    stretches: list
    grams: list
    moments: np.ndarray

    @classmethod
    def of(cls, columns: np.ndarray, terms, y: np.ndarray, folds: int) -> "Design":
        """The design of ``terms`` (their columns ``columns``) and targets ``y``."""
        normal, rms = _unit_rms(columns)
        targets, target_rms = _unit_rms(y)
        chunks = folds * max(1, min(CV_CHUNKS, len(y) // (folds * CV_CHUNK_ROWS)))
        edges = np.linspace(0, len(y), chunks + 1).astype(int)
        stretches = [np.concatenate([np.arange(edges[c], edges[c + 1])
                                     for c in range(fold, chunks, folds)])
                     for fold in range(folds)]
        return cls({term: i for i, term in enumerate(terms)}, normal, rms, targets, target_rms,
                   stretches, [normal[s].T @ normal[s] for s in stretches], normal.T @ targets)

    def extended(self, columns: np.ndarray, terms) -> "Design":
        """This design with the columns ``columns`` of the new ``terms`` after its own."""
        new, rms = _unit_rms(columns)
        grams = []
        for gram, s in zip(self.grams, self.stretches):
            cross = self.normal[s].T @ new[s]
            grams.append(np.block([[gram, cross], [cross.T, new[s].T @ new[s]]]))
        index = dict(self.index)
        index.update({term: len(self.index) + i for i, term in enumerate(terms)})
        return Design(index, np.hstack([self.normal, new]), np.concatenate([self.rms, rms]),
                      self.targets, self.target_rms, self.stretches, grams,
                      np.vstack([self.moments, new.T @ self.targets]))


@dataclass
class LibraryFit:
    """One fit of a library: coefficients (terms, 3) and added-mass growth mu (3,) in physical
    units, the support, each equation's threshold and cross-validated normalised MSE; the
    standard errors are zero until the fit is the one kept."""

    terms: tuple
    breakpoint: float | None
    knee: float | None
    coef: np.ndarray
    added_mass: np.ndarray
    added_mass_error: np.ndarray
    support: np.ndarray
    standard_errors: np.ndarray
    thresholds: list
    cv_mse: list
    aliased: int
    ridges: list  # per equation, the ridge its selection chose

    @functools.cached_property
    def selected(self) -> tuple[np.ndarray, tuple, np.ndarray]:
        """The rows of the terms any equation selected, those terms and their coefficients."""
        used = np.flatnonzero(self.support.any(axis=1))
        return used, tuple(self.terms[i] for i in used), self.coef[used]


@dataclass
class _AddedColumns:
    """A library's normal equations factored once per equation, scoring columns H added to it:
    the fall in the squared error of a least-squares fit on A (Gram G = A'A, moment m = A't)
    from adding H is r' S^-1 r, with S = H'H - H'A G^-1 A'H and r = H't - H'A G^-1 m, so a
    candidate costs its products with ``others`` (the library's unit-RMS columns, then each
    equation's target and added-mass column) and a solve of the size of H."""

    others: np.ndarray
    bases: list  # per equation: (Cholesky factor, solution, squared error)
    width: int  # the library's columns in ``others``
    size: int  # columns per equation after them: the target (and the added-mass column)
    ridge: float

    def sse(self, own: np.ndarray, cross: np.ndarray) -> float:
        """The squared error summed over the equations (normalised units) with columns whose
        Gram matrix is ``own`` and products with ``others`` ``cross`` (unscaled: brought to unit
        RMS here, as in the fit, with the fit's ridge)."""
        rows = len(self.others)
        rms = np.sqrt(np.maximum(np.diag(own), 0.0) / rows)
        rms = np.where(rms > 0, rms, 1.0)
        own = own / np.outer(rms, rms)
        cross = cross / rms
        own.flat[::len(own) + 1] += self.ridge * rows
        total = 0.0
        for j, (factor, solved, base_sse) in enumerate(self.bases):
            column = self.width + j * self.size  # the equation's target, then its mass column
            shared = np.vstack([cross[:self.width], cross[column + 1:column + self.size]])
            schur = own - shared.T @ cho_solve(factor, shared, check_finite=False)
            reduced = cross[column] - shared.T @ solved
            total += base_sse - float(reduced @ np.linalg.solve(schur, reduced))
        return total


def _per_sample(columns: np.ndarray) -> np.ndarray:
    """The regression's rows of per-sample columns: the samples themselves."""
    return columns


def _refined_minimum(scores, candidates: np.ndarray, points: int = BREAKPOINT_CANDIDATES,
                     refinements: int = REFINEMENTS) -> float:
    """The minimiser of ``scores`` (a function of an ascending array of points, one score
    each) over ``candidates``, then over ``refinements`` grids of ``points`` between the best
    point's neighbours."""
    grid = candidates
    for refinement in range(refinements + 1):
        values = scores(grid)
        best = int(np.argmin(values))
        lower, upper = grid[max(best - 1, 0)], grid[min(best + 1, len(grid) - 1)]
        if refinement == refinements or not upper > lower:
            break
        grid = np.linspace(lower, upper, points)
    return float(grid[best])


class Abkowitz(Identifier):
    """Sparse Abkowitz-style polynomial regression of a ship's prime-system accelerations."""

    # The library is written in the prime-system inputs and outputs themselves.
    preferred_scaling = "none"
    preferred_output_scaling = "none"
    needs_input_names = True

    def __init__(self, folds: int = 5, thresholds=(0.0, 1e-5, 3e-5, 1e-4, 3e-4, 1e-3, 3e-3,
                                                   1e-2, 3e-2, 1e-1),
                 ridge="auto", iterations: int = 10,
                 depth_terms=("z", "zz", "t", "tt"), added_mass_depth: bool = True,
                 depth_breakpoint="auto", slipstream_knee="auto", test_function="auto"):
        self.folds, self.thresholds, self.ridge, self.iterations = (folds, thresholds, ridge,
                                                                    iterations)
        self.depth_terms = depth_terms
        self.added_mass_depth, self.depth_breakpoint = added_mass_depth, depth_breakpoint
        self.slipstream_knee, self.test_function = slipstream_knee, test_function

    def _check_hyper_parameters(self):
        check_positive("folds", self.folds, integer=True)
        check_positive("iterations", self.iterations, integer=True)
        if self.folds < 2:
            raise ConfigurationError(f"folds must be at least 2, got {self.folds}")
        if not (self.ridge == "auto" or (
                isinstance(self.ridge, (int, float)) and not isinstance(self.ridge, bool)
                and math.isfinite(self.ridge) and self.ridge >= 0)):
            raise ConfigurationError(f"ridge must be \"auto\" (searched with the threshold on "
                                     f"measured data) or a finite number >= 0, got "
                                     f"{self.ridge!r}")
        terms = self.depth_terms
        if not (isinstance(terms, (list, tuple)) and all(
                isinstance(t, str) and t and set(t) <= set(DEPTH_FACTORS) for t in terms)
                and len(set(terms)) == len(terms)):
            raise ConfigurationError(
                "depth_terms must be a list of distinct products of the depth factors z = "
                f"T/(h - T) and t = T/h, written as letters (e.g. [\"z\", \"zz\"] or "
                f"[\"t\", \"tt\", \"ttt\"]), got {terms!r}")
        grid = list(self.thresholds) if isinstance(self.thresholds, (list, tuple)) else None
        if not grid or not all(isinstance(t, (int, float)) and math.isfinite(t) and t >= 0
                               for t in grid):
            raise ConfigurationError("thresholds must be a non-empty list of numbers >= 0, got "
                                     f"{self.thresholds!r}")
        if not isinstance(self.added_mass_depth, bool):
            raise ConfigurationError("added_mass_depth must be true or false, got "
                                     f"{self.added_mass_depth!r}")
        for name, auto, meaning in (
                ("depth_breakpoint", "searched", "the depth parameter z = T/(h - T) > 0 where "
                                                 "the hinge starts"),
                ("slipstream_knee", "searched", "the ratio n'/u' > 0 at which the propeller "
                                                "loading's speed-up equals the inflow"),
                ("test_function", "2 L/U", "the width > 0 [s] of the weak form's test function "
                                           "on recorded trials")):
            value = getattr(self, name)
            if not (value is None or value == "auto" or (
                    isinstance(value, (int, float)) and not isinstance(value, bool)
                    and math.isfinite(value) and value > 0)):
                raise ConfigurationError(f"{name} must be \"auto\" ({auto}), null (none) or "
                                         f"{meaning}, got {value!r}")

    # ------------------------------------------------------------------ fitting
    @property
    def _floor(self) -> float:
        """The ridge of every least-squares solve but the selection's: the fixed ``ridge``, or
        :data:`RIDGE_FLOOR` for "auto"."""
        return RIDGE_FLOOR if self.ridge == "auto" else float(self.ridge)

    def _ridges(self, exact: bool) -> tuple:
        """The ridges the selection searches: for "auto" :data:`RIDGES` on measured data and
        :data:`RIDGES_EXACT` on a simulated plant's exact accelerations (module docstring),
        else the fixed ``ridge``."""
        if self.ridge != "auto":
            return (self._floor,)
        return RIDGES_EXACT if exact else RIDGES

    def _ridged(self, block: np.ndarray, ridge: float | None = None) -> np.ndarray:
        """``block`` (a Gram matrix of unit-RMS columns) with the ridge (``ridge``, default the
        floor, times its mean diagonal) added to its diagonal in place."""
        ridge = self._floor if ridge is None else ridge
        block.flat[::len(block) + 1] += ridge * np.trace(block) / len(block)
        return block

    def _solve(self, gram, moment, support, memo=None, ridge: float | None = None):
        """Ridge solution on the columns in ``support`` (normalised units; ``ridge`` default
        the floor); ``memo`` (a dict) keeps the solutions of one Gram matrix and ridge by
        support, which STLSQ revisits."""
        key = support.tobytes()
        if memo is not None and key in memo:
            return memo[key]
        coef = np.zeros(len(moment))
        index = np.flatnonzero(support)
        if index.size:
            block = self._ridged(gram[np.ix_(index, index)], ridge)  # a copy, ridged in place
            try:  # symmetric positive definite: Cholesky, half the work of a general solve
                coef[index] = cho_solve(cho_factor(block, check_finite=False),
                                        moment[index], check_finite=False)
            except np.linalg.LinAlgError:  # lost definiteness to rounding: the general solver
                coef[index] = np.linalg.solve(block, moment[index])
        if memo is not None:
            memo[key] = coef
        return coef

    def _stlsq(self, gram, moment, threshold, kept_always, start, memo=None, ridge=None):
        """STLSQ from ``start``, the solution on every column (the same for every threshold)."""
        support = np.ones(len(moment), dtype=bool)
        coef = start
        for _ in range(self.iterations):
            kept = (np.abs(coef) >= threshold) | kept_always
            if np.array_equal(kept, support):
                break
            support = kept
            coef = self._solve(gram, moment, support, memo, ridge)
        return coef

    def _thresholds(self, exact: bool) -> tuple:
        """The thresholds the selection searches: the grid on measured data; its least alone
        on a simulated plant's exact accelerations (module docstring)."""
        return (min(self.thresholds),) if exact else tuple(self.thresholds)

    def _select(self, blocks, kept_always, ridges, thresholds):
        """STLSQ of one equation with the threshold (of ``thresholds``) and the ridge (of
        ``ridges``) chosen together by cross-validation on ``blocks``, a list of (columns,
        target, Gram, moment) of the folds of the data: (coefficients, threshold, ridge, CV
        MSE), all in normalised units."""
        total_gram = sum(b[2] for b in blocks)
        total_moment = sum(b[3] for b in blocks)
        every = np.ones(len(total_moment), dtype=bool)
        folds = [(total_gram - gram, total_moment - moment) for _, _, gram, moment in blocks]
        # A held-out block's squared error from its own Gram matrix and moment: |A c - t|^2 =
        # c'(A'A)c - 2 c'(A't) + t't, a few hundred operations where A c would take N times as
        # many (normalised units: t't is of the order of the rows, the error many digits above
        # the rounding).
        squares = [float(target @ target) for _, target, _, _ in blocks]
        rows = sum(len(b[1]) for b in blocks)
        scores = {}  # (ridge, threshold) -> CV MSE
        for ridge in ridges:
            starts = [(gram, moment, self._solve(gram, moment, every, None, ridge), {})
                      for gram, moment in folds]
            for threshold in thresholds:
                error = 0.0
                for (_, _, held_gram, held_moment), square, (gram, moment, start, memo) in zip(
                        blocks, squares, starts):
                    fitted = self._stlsq(gram, moment, threshold, kept_always, start, memo,
                                         ridge)
                    error += (float(fitted @ held_gram @ fitted - 2.0 * fitted @ held_moment)
                              + square)
                scores[ridge, threshold] = error / rows
        ridge, threshold = min(scores, key=scores.get)  # the first of equal scores: least ridge
        start = self._solve(total_gram, total_moment, every, None, ridge)
        return (self._stlsq(total_gram, total_moment, threshold, kept_always, start, None,
                            ridge), float(threshold), float(ridge), scores[ridge, threshold])

    def _normal_equations(self, design: Design, terms) -> NormalEquations:
        """The normal equations of the library ``terms`` (each a column of ``design``): the
        Gram matrix of each block restricted to the columns the data can tell apart."""
        columns = np.array([design.index[term] for term in terms])
        # Terms the data cannot tell from earlier ones (z and z^2 in deep water only, say) are
        # left out, so that the remaining normal equations are well posed.
        active, exact = self._independent(sum(design.grams)[np.ix_(columns, columns)],
                                          design.moments[columns], design.targets)
        used = columns[active]
        return NormalEquations(design, design.normal[:, used], design.rms[columns],
                               [gram[np.ix_(used, used)] for gram in design.grams], active,
                               exact)

    def _fit_library(self, x, y, terms, breakpoint, knee, added_mass,
                     equations: NormalEquations, progress=None) -> LibraryFit:
        """Select and fit ``terms`` (with the hinge at ``breakpoint``, the slipstream knee
        ``knee``; their normal equations ``equations``; with each equation's added-mass growth
        where ``added_mass``; at the ridges of :meth:`_ridges`) on inputs ``x`` and
        accelerations ``y``."""
        normal, rms, grams, active = (equations.normal, equations.rms, equations.grams,
                                      equations.active)
        targets, target_rms = equations.design.targets, equations.design.target_rms
        stretches = equations.design.stretches
        # The wind terms are never thresholded away: beside the hull's forces they are small in
        # one-step error, but steady, and a steady yaw moment is what a free run integrates.
        wind = np.array([terms[i][:1] in [(w,) for w in WIND_INPUTS] for i in active],
                        dtype=bool)
        z = x[:, self.columns_["z"]]
        coef = np.zeros((len(terms), len(EQUATIONS)))
        mass = np.zeros(len(EQUATIONS))
        chosen, ridges, cv_mse = [], [], []
        for j, equation in enumerate(EQUATIONS):
            for with_mass in ((True, False) if added_mass else (False,)):
                target, kept = targets[:, j], wind
                blocks = [(normal[s], target[s], gram, normal[s].T @ target[s])
                          for s, gram in zip(stretches, grams)]
                if with_mass:  # a_j = F_j - mu_j z a_j: the column -z a_j, always kept
                    extra, extra_rms = _unit_rms(-z * y[:, j])
                    extra = extra[:, None]
                    blocks = [_bordered(columns, extra[s], target, gram, moment)
                              for s, (columns, target, gram, moment) in zip(stretches, blocks)]
                    kept = np.append(wind, True)
                fitted, threshold, chosen_ridge, score = self._select(
                    blocks, kept, self._ridges(equations.exact),
                    self._thresholds(equations.exact))
                if not with_mass:
                    break
                mu = fitted[-1] * target_rms[j] / extra_rms
                if mu >= 0:  # the mass grows in shallow water; else refit without it
                    mass[j] = mu
                    fitted = fitted[:-1]
                    break
            coef[active, j] = fitted * target_rms[j] / rms[active]
            chosen.append(threshold)
            ridges.append(chosen_ridge)
            cv_mse.append(score)
            if progress:
                progress((j + 1) / len(EQUATIONS), f"{equation}: threshold {threshold:g}, "
                         f"{np.count_nonzero(fitted)} terms")
        return LibraryFit(terms, breakpoint, knee, coef, mass, np.zeros_like(mass), coef != 0,
                          np.zeros_like(coef), chosen, cv_mse, len(terms) - len(active), ridges)

    def _with_standard_errors(self, fit: LibraryFit, x, y, rows, correlated=1.0) -> LibraryFit:
        """``fit`` with the standard errors of its selected terms (formed for the fit that is
        kept only: they need the selected columns over every sample; ``rows`` maps per-sample
        columns to the regression's rows, each of whose residuals is correlated with
        ``correlated`` rows in all: the variance is inflated by that)."""
        used, terms, _ = fit.selected
        design = rows(library_matrix(NUMPY, x, self.columns_, terms, fit.breakpoint, fit.knee))
        z = x[:, self.columns_["z"]]
        errors, mass_error = np.zeros_like(fit.coef), np.zeros_like(fit.added_mass)
        for j, mu in enumerate(fit.added_mass):
            chosen = fit.support[used, j]
            index = used[chosen]
            errors[index, j], mass_error[j] = (math.sqrt(correlated) * e for e in
                                               self._standard_errors(design[:, chosen], y[:, j],
                                                                     fit.coef[index, j],
                                                                     z if mu else None, mu,
                                                                     fit.ridges[j]))
        return dataclasses.replace(fit, standard_errors=errors, added_mass_error=mass_error)

    def _independent(self, gram, moments, targets) -> tuple[np.ndarray, bool]:
        """The columns (unit RMS, Gram matrix ``gram``, products with the ``targets`` at unit
        RMS ``moments``) the fit uses, and whether the data are exact: :func:`independent_columns`
        at :data:`COLLINEAR`, or at :data:`COLLINEAR_EXACT` where least squares on those leaves
        every equation's normalised residual below :data:`EXACT_RESIDUAL`, as a simulated
        plant's accelerations do."""
        active = independent_columns(gram, COLLINEAR)
        block = self._ridged(gram[np.ix_(active, active)])
        moments = moments[active]
        explained = np.sum(moments * cho_solve(cho_factor(block, check_finite=False), moments,
                                               check_finite=False), axis=0)
        if np.all(1.0 - explained / np.sum(targets ** 2, axis=0) < EXACT_RESIDUAL):
            return independent_columns(gram, COLLINEAR_EXACT), True
        return active, False

    def _standard_errors(self, columns, y, coef, z, mu, ridge):
        """Least-squares standard errors of one equation's coefficients (and of mu where z is
        given) with the equation's ``ridge``."""
        if z is not None:
            columns = np.hstack([columns, (-z * y)[:, None]])
            coef = np.append(coef, mu)
        if not coef.size:
            return np.zeros(0), 0.0
        residual = y - columns @ coef
        variance = float(residual @ residual) / max(len(y) - coef.size, 1)
        scale = np.sqrt(np.mean(columns ** 2, axis=0))
        scale = np.where(scale > 0, scale, 1.0)
        inverse = np.linalg.inv((columns / scale).T @ (columns / scale)
                                + ridge * len(y) * np.eye(coef.size))
        errors = np.sqrt(np.maximum(np.diag(inverse) * variance, 0.0)) / scale
        return (errors[:-1], float(errors[-1])) if z is not None else (errors, 0.0)

    def _breakpoint_candidates(self, z):
        """Depths where a hinge could start: quantiles of the shallow data's z, and points evenly
        spaced in t = z/(1 + z) over the same range (where a ship recipe's draws leave few
        depths, between clusters, the quantiles alone are far apart)."""
        shallow = z[z > z.min() + 0.5 * DEPTH_SPREAD]
        if shallow.size < 10 * len(HULL):
            return np.zeros(0)
        quantiles = np.quantile(shallow, np.linspace(0.02, 0.9, BREAKPOINT_CANDIDATES))
        low, high = quantiles[0] / (1.0 + quantiles[0]), quantiles[-1] / (1.0 + quantiles[-1])
        even = np.linspace(low, high, BREAKPOINT_CANDIDATES)
        return np.unique(np.concatenate([quantiles, even / (1.0 - even)]))

    def _added_columns(self, x, equations: NormalEquations, added_mass) -> "_AddedColumns":
        """The scorer of columns added to the library of ``equations`` (each equation's
        added-mass column bordering it where ``added_mass``)."""
        design, gram, targets = equations.normal, sum(equations.grams), equations.design.targets
        z = x[:, self.columns_["z"]]
        others, bases = [design], []  # the columns an added one is crossed with
        for j in range(len(EQUATIONS)):
            target, extra = targets[:, j], None
            normal, moment = gram, design.T @ target
            if added_mass:  # the equation's added-mass column borders the library's
                extra = _unit_rms(-z * target)[0][:, None]
                _, _, normal, moment = _bordered(design, extra, target, gram, moment)
            factor = cho_factor(self._ridged(normal.copy()), check_finite=False)
            solved = cho_solve(factor, moment, check_finite=False)
            bases.append((factor, solved, float(target @ target - moment @ solved)))
            others += [target[:, None]] + ([extra] if added_mass else [])
        return _AddedColumns(np.hstack(others), bases, design.shape[1],
                             2 if added_mass else 1, self._floor)

    def _search_breakpoint(self, x, scorer: "_AddedColumns"):
        """The hinge start z_s at which the library (``scorer``: the first fit's, with its
        added-mass columns) and the hinge terms fit the targets best by least squares: a grid of
        candidate depths, then finer grids between the best point's neighbours; None when no
        depth is a candidate. H = D max(z - z_s, 0) for the hull terms D, so every product with
        H is a sum over the samples deeper than the hinge's start of products with D and z D:
        summed once per stretch of depth between candidates, a whole grid costs little more
        than one candidate."""
        z = x[:, self.columns_["z"]]
        candidates = self._breakpoint_candidates(z)
        if not candidates.size:
            return None
        # The samples in order of depth, so that each stretch between candidates is a slice.
        order = np.argsort(z, kind="stable")
        depth, others = z[order, None], scorer.others[order]
        hull = library_matrix(NUMPY, x, self.columns_, HULL)[order]

        def scores(points):
            """Per point (ascending): the squared error with the hinge there."""
            edges = np.concatenate([np.searchsorted(depth[:, 0], points, side="right"),
                                    [len(depth)]])
            parts = []  # the stretch after each point: sums of D'z^2 D, D'z D, D'D, others'zD ...
            for first, last in zip(edges[:-1], edges[1:]):
                d, deep = hull[first:last], depth[first:last]
                parts.append((d.T @ (d * deep ** 2), d.T @ (d * deep), d.T @ d,
                              others[first:last].T @ (d * deep), others[first:last].T @ d))
            # Every sample deeper than point b lies in a stretch from b on: the tail sums.
            square, linear, plain, cross_z, cross = (np.cumsum(np.array(part)[::-1], axis=0)[::-1]
                                                     for part in zip(*parts))
            return [scorer.sse(square[b] - 2.0 * point * linear[b] + point ** 2 * plain[b],
                               cross_z[b] - point * cross[b]) for b, point in enumerate(points)]

        return _refined_minimum(scores, candidates)

    def _search_knee(self, x, scorer: "_AddedColumns", rows):
        """The slipstream knee k (:data:`SLIPSTREAM`) at which the library (``scorer``) and the
        slipstream terms :data:`KNEE_TERMS` fit the targets best by least squares: a grid
        geometric in k from a sixteenth of the data's 1st percentile of |n'|/u' to twice its
        99th (the square root's bend can lie anywhere over the data and a little beyond them),
        then finer grids between the best point's neighbours; None where the propeller loading
        n'/u' varies by less than 10 % (the square root is then a constant times u')."""
        base = _BaseVariables(NUMPY, x, self.columns_)
        ratio = np.abs(base["n"][:, 0]) / np.maximum(base["u"][:, 0], 1e-12)
        low, high = np.quantile(ratio, (0.01, 0.99))
        if not (low > 0 and high > 1.1 * low):
            return None
        candidates = np.geomspace(low / 16.0, 2.0 * high, KNEE_CANDIDATES)

        def scores(points):
            out = []
            for knee in points:
                columns = rows(library_matrix(NUMPY, x, self.columns_, KNEE_TERMS, knee=knee))
                out.append(scorer.sse(columns.T @ columns, scorer.others.T @ columns))
            return out

        return _refined_minimum(scores, candidates, KNEE_CANDIDATES // 2, KNEE_REFINEMENTS)

    @staticmethod
    def _per_equation(full: LibraryFit, chosen) -> LibraryFit:
        """Equation j as ``chosen[j]`` fitted it (each a fit of a sub-library of ``full``'s
        terms, ``full`` itself included), on ``full``'s terms."""
        arrays = {name: getattr(full, name).copy() for name in ("coef", "support", "added_mass")}
        thresholds, cv_mse, ridges = list(full.thresholds), list(full.cv_mse), list(full.ridges)
        for j, fit in enumerate(chosen):
            if fit is full:
                continue
            rows = [full.terms.index(term) for term in fit.terms]
            for name in ("coef", "support"):
                arrays[name][:, j] = 0
                arrays[name][rows, j] = getattr(fit, name)[:, j]
            arrays["added_mass"][j] = fit.added_mass[j]
            thresholds[j], cv_mse[j], ridges[j] = fit.thresholds[j], fit.cv_mse[j], fit.ridges[j]
        return LibraryFit(full.terms, full.breakpoint, full.knee, arrays["coef"],
                          arrays["added_mass"], np.zeros(len(EQUATIONS)), arrays["support"],
                          np.zeros_like(arrays["coef"]), thresholds, cv_mse, full.aliased,
                          ridges)

    def fit(self, x, y, validation=None, monitor=None, progress=None, input_names=None,
            weak_form=None):
        """Fit on the per-sample pairs ``x``, ``y`` or, where ``weak_form`` (a
        :class:`surrogates.weak_form.WeakForm` of the same training data: recorded trials) is
        given, on its rows: every column and target of the regression is then the weak form's
        (``x`` and ``y`` only give the summary's one-step error)."""
        self._check_hyper_parameters()
        x, y = self._check_training_data(x, y)
        report = progress or (lambda fraction, message: None)
        names = tuple(input_names or ())
        missing = [column for column in INPUTS.values() if column not in names]
        if missing or y.shape[1] != len(EQUATIONS):
            raise ConfigurationError(
                "abkowitz is a ship's manoeuvring model: it needs the prime-system inputs "
                f"{', '.join(INPUTS.values())} and the surge, sway and yaw accelerations (a "
                f"rudder- and shaft-driven ship); got inputs {', '.join(names) or 'unnamed'}")
        self.n_features_in_ = x.shape[1]
        wind = all(column in names for column in WIND_INPUTS.values())
        self.columns_ = {short: names.index(column) for short, column in
                         {**INPUTS, **(WIND_INPUTS if wind else {})}.items()}
        # The regression's inputs, targets and rows: per sample, or the weak form's. The weak
        # form tests whole stretches of run, so the depth breakpoint (searched over the samples
        # in order of depth) and the added mass (a column -z a_j of per-sample accelerations)
        # are left out there (a fixed breakpoint is kept).
        inputs, targets, rows = x, y, _per_sample
        if weak_form is not None:
            inputs, targets, rows = weak_form.inputs, weak_form.targets, weak_form.columns
        z = inputs[:, self.columns_["z"]]
        depths = float(z.max() - z.min()) >= DEPTH_SPREAD
        added_mass = self.added_mass_depth and depths and weak_form is None
        searched = self.depth_breakpoint == "auto" and depths and weak_form is None
        fixed = (None if self.depth_breakpoint in ("auto", None) or not depths
                 else float(self.depth_breakpoint))
        knee_searched = self.slipstream_knee == "auto"
        knee = None if self.slipstream_knee in ("auto", None) else float(self.slipstream_knee)
        stages = 4 + searched + knee_searched

        def stage(index, label):
            return lambda f, m: report((index + f) / stages, f"{label}{m}")

        def library(drift, race, hinge, loaded_inflow):
            return term_library(self.depth_terms, wind, hinge, drift, race, loaded_inflow)

        def fitted(terms, point, knee, index, label):
            return self._fit_library(inputs, targets, terms, point, knee, added_mass,
                                     self._normal_equations(design, terms), stage(index, label))

        # The hinge's depth and the slipstream's knee are searched on the normal equations of the
        # library without them; the hinge is kept only where it lowers the summed
        # cross-validated error of the three equations to PARSIMONY of the library's without
        # it, and so is the slipstream on measured data. On a simulated plant's exact
        # accelerations the slipstream (the physics of every propeller-driven rudder) is kept
        # wherever a knee is found: there the one-step errors of two libraries this close are
        # both the bias of near-collinear terms extrapolated between the folds, and do not rank
        # their free runs. Each equation's propeller-race family, which holds it, is kept only
        # where it earns its place (below). Every library is drawn from one design.
        first = library(True, True, fixed is not None, knee is not None)
        design = Design.of(rows(library_matrix(NUMPY, inputs, self.columns_, first, fixed, knee)),
                           first, targets, self.folds)
        equations = self._normal_equations(design, first)
        exact = equations.exact
        if self.ridge == "auto" and monitor is not None and not exact:
            return self._fit_at_each_ridge(x, y, monitor, report, names, weak_form)
        candidate, without = None, None  # the searched breakpoint; the fit without the knee
        if searched or knee_searched:
            scorer = self._added_columns(inputs, equations, added_mass)
            if searched:
                candidate = self._search_breakpoint(inputs, scorer)
            knee = self._search_knee(inputs, scorer, rows) if knee_searched else knee
            del scorer
            report(knee_searched / stages, "knee searched")
            new = [term for term in library(True, True, candidate is not None, knee is not None)
                   if term not in design.index]
            if new:
                design = design.extended(
                    rows(library_matrix(NUMPY, inputs, self.columns_, new, candidate, knee)), new)
            if knee_searched and knee is not None and not exact:
                without = self._fit_library(inputs, targets, first, fixed, None, added_mass,
                                            equations)
        del equations
        fit = fitted(library(True, True, fixed is not None, knee is not None), fixed, knee,
                     knee_searched, "")
        if without is not None and not sum(fit.cv_mse) < PARSIMONY * sum(without.cv_mse):
            fit, knee = without, None
        if candidate is not None:
            hinged = fitted(library(True, True, True, knee is not None), candidate, knee,
                            knee_searched + 1, "breakpoint, ")
            if sum(hinged.cv_mse) < PARSIMONY * sum(fit.cv_mse):
                fit = hinged
        # Each equation keeps the large-drift and the propeller-race terms only where leaving
        # the family out raises its cross-validated error beyond 1/PARSIMONY of the full
        # library's: on noisy data (recorded trials), beyond what the ridge lets them resolve,
        # they only add variance to a free run.
        hinge, point = fit.breakpoint is not None, fit.breakpoint
        fits = {(True, True): fit}
        for index, (drift, race) in enumerate(((False, True), (True, False))):
            fits[drift, race] = fitted(
                library(drift, race, hinge, knee is not None), point, knee, stages - 3 + index,
                "small drift, " if race else "no propeller race, ")
        kept = [(a < PARSIMONY * b, a < PARSIMONY * c) for a, b, c in
                zip(fit.cv_mse, fits[False, True].cv_mse, fits[True, False].cv_mse)]
        if (False, False) in kept:
            fits[False, False] = fitted(library(False, False, hinge, False), point, knee,
                                        stages - 1, "classic, ")
            # The two families overlap (the stern-flow terms hold drift-angle rudder terms):
            # an equation that can do without either but not without both keeps the smaller,
            # the large-drift terms, unless the propeller race alone fits better by as much.
            for j, error in enumerate(fit.cv_mse):
                if kept[j] == (False, False) and error < PARSIMONY * fits[False, False].cv_mse[j]:
                    kept[j] = ((False, True) if fits[False, True].cv_mse[j]
                               < PARSIMONY * fits[True, False].cv_mse[j] else (True, False))
        self.large_drift_, self.propeller_race_ = (tuple(k[i] for k in kept) for i in (0, 1))
        report(1.0, "families chosen")
        fit = self._with_standard_errors(
            self._per_equation(fit, [fits[k] for k in kept]), inputs, targets, rows,
            1.0 if weak_form is None else weak_form.correlated_rows)
        self.fit_ = fit
        residual = y - self._evaluate(NUMPY, x, fit)
        self.summary_ = {
            "library_terms": len(fit.terms),
            "aliased_terms": fit.aliased,
            "selected_terms": {e: int(fit.support[:, j].sum()) for j, e in enumerate(EQUATIONS)},
            "thresholds": dict(zip(EQUATIONS, fit.thresholds)),
            "ridges": dict(zip(EQUATIONS, fit.ridges)),
            "ridge_free_run_nrmse": None,
            "ridge_fallback": None,
            "cv_mse_normalised": dict(zip(EQUATIONS, fit.cv_mse)),
            "train_mse": float(np.mean(residual ** 2)),
            "large_drift_terms": dict(zip(EQUATIONS, self.large_drift_)),
            "propeller_race_terms": dict(zip(EQUATIONS, self.propeller_race_)),
            "depth_breakpoint": (None if fit.breakpoint is None else
                                 {"z": fit.breakpoint, "h_over_T": 1.0 + 1.0 / fit.breakpoint}),
            "slipstream_knee": fit.knee,
            "weak_form": None if weak_form is None else weak_form.summary,
            "coefficients": self.coefficients()}
        if exact and self.ridge == "auto" and monitor is not None \
                and not math.isfinite(float(monitor(self.predict))):
            self._refit_at_the_floor(x, y, report, names, weak_form)
        return self

    def _adopt(self, fitted: "Abkowitz") -> None:
        """Take the fitted attributes (those ending in ``_``) of ``fitted``, a fit of the same
        data at other settings, as this model's own."""
        for name, value in vars(fitted).items():
            if name.endswith("_"):
                setattr(self, name, value)

    def _refit_at_the_floor(self, x, y, report, input_names, weak_form):
        """The fit at :data:`RIDGE_FLOOR` in place of this one, whose ridges cross-validated on
        exact accelerations flew the validation runs to divergence: on data that leave much
        of the envelope out (a few thousand samples) the least ridges fit what the data hold
        exactly and extrapolate the rest without bound; the floor, the largest of
        :data:`RIDGES_EXACT`, damps the near-collinear terms most."""
        floor = type(self)(**{**self.get_params(), "ridge": RIDGE_FLOOR})
        self._adopt(floor.fit(x, y, progress=report, input_names=input_names,
                              weak_form=weak_form))
        self.summary_ = {**self.summary_, "ridge_fallback": (
            f"the cross-validated ridges' validation free run diverged: refitted at the floor "
            f"{RIDGE_FLOOR:g}")}

    def _fit_at_each_ridge(self, x, y, monitor, report, input_names, weak_form):
        """``ridge="auto"`` on measured data with validation runs (module docstring): the whole
        fit at each of :data:`RIDGE_CANDIDATES`, as at that fixed ridge, and the one whose free
        run over the validation runs errs least kept (a diverged one scores inf); where every
        candidate diverges, the fit without the monitor (the ridge cross-validated)."""
        candidates, scores = [], []
        for index, ridge in enumerate(RIDGE_CANDIDATES):
            def stage(fraction, message, index=index, ridge=ridge):
                report((index + fraction) / len(RIDGE_CANDIDATES), f"ridge {ridge:g}: {message}")
            candidate = type(self)(**{**self.get_params(), "ridge": ridge})
            candidates.append(candidate.fit(x, y, progress=stage, input_names=input_names,
                                            weak_form=weak_form))
            scores.append(float(monitor(candidate.predict)))
        if not min(scores) < math.inf:
            return self.fit(x, y, progress=report, input_names=input_names, weak_form=weak_form)
        self._adopt(candidates[int(np.argmin(scores))])
        self.summary_ = {**self.summary_, "ridge_free_run_nrmse": {
            f"{r:g}": (None if math.isinf(e) else e) for r, e in zip(RIDGE_CANDIDATES, scores)}}
        return self

    def coefficients(self) -> dict:
        """Selected coefficient name -> [value, standard error] (prime-system accelerations;
        the added-mass growth mu_j as X_udot_z, Y_vdot_z, N_rdot_z)."""
        fit, out = self.fit_, {}
        for j, equation in enumerate(EQUATIONS):
            for i in np.flatnonzero(fit.support[:, j]):
                out[term_name(equation, fit.terms[i])] = [float(fit.coef[i, j]),
                                                          float(fit.standard_errors[i, j])]
            if fit.added_mass[j]:
                out[f"{equation}_{ACCELERATIONS[equation]}_z"] = [
                    float(fit.added_mass[j]), float(fit.added_mass_error[j])]
        return out

    # ------------------------------------------------------------------ evaluation
    def _evaluate(self, ops, x, fit: LibraryFit):
        """The accelerations (N, 3) of ``fit``, or None when it selected no term: the selected
        terms' forces, divided by each equation's generalised mass 1 + mu_j z; the same formula
        for numpy, torch and the ONNX graph."""
        used, terms, coef = fit.selected
        if not used.size:
            return None if ops is not NUMPY else np.zeros((len(x), len(EQUATIONS)))
        design = library_matrix(ops, x, self.columns_, terms, fit.breakpoint, fit.knee)
        forces = ops.matmul(design, coef)
        if not fit.added_mass.any():
            return forces
        z = ops.columns(x, self.columns_["z"], self.columns_["z"] + 1)
        return forces / (z * ops.const(fit.added_mass[None, :]) + 1.0)

    def _selected(self, ops, x):
        """The fitted model's accelerations on the ``ops`` backend (None: no term selected)."""
        return self._evaluate(ops, x, self.fit_)

    def predict(self, x):
        return self._evaluate(NUMPY, self._check_predict_input(x), self.fit_)

    def onnx_forward(self, graph, x: str) -> str:
        from vesselfmu.surrogates.onnx_export import Symbol, SymbolOps
        selected = self._selected(SymbolOps(graph), Symbol(graph, x))
        if selected is None:
            return graph.matmul(graph.columns(x, 0, 1), np.zeros((1, len(EQUATIONS))))
        return selected.name
