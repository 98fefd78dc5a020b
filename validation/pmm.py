"""Planar-motion-mechanism (captive) tests: prescribed motions, forces, linear derivatives.

The ship is forced along a prescribed path at carriage speed U (validation.md, seed 001):

* static drift: u = U cos(beta), v = -U sin(beta), r = 0;
* pure sway: y = y0 sin(w t), psi = 0: v = y0 w cos(w t), v_dot = -y0 w^2 sin(w t);
* pure yaw: y = y0 sin(w t), psi = psi0 cos(w t) with tan(psi0) = y0 w / U (no drift):
  r = -psi0 w sin(w t), r_dot = -psi0 w^2 cos(w t);
* combined yaw and drift: pure yaw with a constant drift angle.

Frequencies are given non-dimensionally, w' = w L / U. The propeller turns at the
self-propulsion speed for U (the straight-line speed at that depth), capped at the shaft limit;
the rudder is amidships. Runs are flown on a captive FMU through fmpy (forces are read after the
inputs of each sample are set). Linear derivatives follow from the Fourier components of the
force over whole periods: with F = F0 + F_s sin(w t) + F_c cos(w t),
Y_v = Y_c / (y0 w), Y_vdot = -Y_s / (y0 w^2) (pure sway), N_r = -N_s / (psi0 w),
N_rdot = -N_c / (psi0 w^2) (pure yaw), likewise for the other force; static drift gives the
slopes dY/dv, dN/dv at v = 0. They are reported in the prime system: force / (U^2 L^2),
moment / (U^2 L^3), with v' = v / U, r' = r L / U and accelerations per U^2 / L.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from vesselfmu.plants import Plant
from vesselfmu.plants.surface import bisect_root
from vesselfmu.plants.tanker import straight_line_speed
from vesselfmu.surrogates.fmu_runner import FmuFile

from .metrics import error_metrics

KNOT = 1852.0 / 3600.0
INPUTS = ("u", "v", "r", "u_dot", "v_dot", "r_dot", "rudder_angle", "shaft_speed", "water_depth")
FORCES = ("X", "Y", "N")
SAMPLES_PER_PERIOD = 100


@dataclass(frozen=True)
class PMMRun:
    """One captive run. Angles in deg; ``frequency`` is w' = w L / U."""

    kind: str
    speed: float
    depth_ratio: float
    drift: float = 0.0
    amplitude: float = 0.0
    frequency: float = 0.0
    periods: int = 2

    @property
    def name(self) -> str:
        parts = [self.kind, f"U{self.speed / KNOT:.0f}kn", f"hT{self.depth_ratio:g}"]
        if self.drift:
            parts.append(f"b{self.drift:g}")
        if self.amplitude:
            parts.append(f"a{self.amplitude:g}w{self.frequency:g}")
        return "_".join(parts)

    def kinematics(self, length: float):
        """(time [s], dict of u, v, r, u_dot, v_dot, r_dot arrays)."""
        U, beta = self.speed, math.radians(self.drift)
        if self.kind == "static_drift":
            t = np.linspace(0.0, 60.0, 13)
            zeros = np.zeros_like(t)
            return t, {"u": U * math.cos(beta) + zeros, "v": -U * math.sin(beta) + zeros,
                       "r": zeros, "u_dot": zeros, "v_dot": zeros, "r_dot": zeros}
        w = self.frequency * U / length
        period = 2.0 * math.pi / w
        t = np.arange(self.periods * SAMPLES_PER_PERIOD) * period / SAMPLES_PER_PERIOD
        zeros = np.zeros_like(t)
        if self.kind == "pure_sway":
            y0 = U * math.tan(math.radians(self.amplitude)) / w  # amplitude: peak drift angle
            return t, {"u": U + zeros, "v": y0 * w * np.cos(w * t), "r": zeros, "u_dot": zeros,
                       "v_dot": -y0 * w * w * np.sin(w * t), "r_dot": zeros}
        psi0 = math.radians(self.amplitude)
        return t, {"u": U * math.cos(beta) + zeros, "v": -U * math.sin(beta) + zeros,
                   "r": -psi0 * w * np.sin(w * t), "u_dot": zeros, "v_dot": zeros,
                   "r_dot": -psi0 * w * w * np.cos(w * t)}

    def carriage_path(self, length: float) -> dict:
        """Sway position y [m], heading psi [rad] and course over ground [rad] relative to the
        carriage, per sample of :meth:`kinematics` (what a PMM records besides the forces; the
        surge position relative to the carriage is zero by construction). Heading includes the
        drift angle; the course is the direction of the ship's velocity over ground,
        psi + atan2(v, u)."""
        t, motion = self.kinematics(length)
        U, beta = self.speed, math.radians(self.drift)
        if self.kind == "static_drift":
            path = {"y": np.zeros_like(t), "psi": np.full_like(t, beta)}
        else:
            w = self.frequency * U / length
            amplitude = math.radians(self.amplitude)
            y0 = U * math.tan(amplitude) / w  # sway: peak drift angle; yaw: peak heading
            path = {"y": y0 * np.sin(w * t), "psi": np.zeros_like(t) if self.kind == "pure_sway"
                    else beta + amplitude * np.cos(w * t)}
        path["course"] = path["psi"] + np.arctan2(motion["v"], motion["u"])
        return path


def seed001_matrix(speeds_kn=(6.0, 11.0, 16.0), depth_ratios=(2.0, 1.2)) -> list[PMMRun]:
    """Seed 001's test matrix: drifts 0, +-2.5, +-5, +-10 deg; sway at 5 and 10 deg peak drift;
    yaw amplitudes 5, 10, 15 deg; combined yaw (10 deg) and drift (+-5, +-10 deg); two
    frequencies w' = 0.4 and 0.8."""
    runs = []
    for ratio in depth_ratios:
        for knots in speeds_kn:
            U = knots * KNOT
            runs += [PMMRun("static_drift", U, ratio, drift=b)
                     for b in (0.0, 2.5, -2.5, 5.0, -5.0, 10.0, -10.0)]
            for w in (0.4, 0.8):
                runs += [PMMRun("pure_sway", U, ratio, amplitude=a, frequency=w) for a in (5, 10)]
                runs += [PMMRun("pure_yaw", U, ratio, amplitude=a, frequency=w)
                         for a in (5, 10, 15)]
            runs += [PMMRun("yaw_drift", U, ratio, drift=b, amplitude=10.0, frequency=0.4)
                     for b in (5.0, -5.0, 10.0, -10.0)]
    return runs


def self_propulsion_speed(U: float, depth: float, params) -> float:
    """Shaft speed [rpm] whose straight-line speed is U at that depth (capped at the limit)."""
    high = params.shaft_speed_limit
    if straight_line_speed(high, depth, params) <= U:
        return high
    return bisect_root(lambda shaft: U - straight_line_speed(shaft, depth, params), 1e-3, high,
                       f"no shaft speed reaches {U} m/s")


def run_inputs(run: PMMRun, plant: Plant):
    """(time, input matrix (N, 9) in :data:`INPUTS` order) of a run for the plant's particulars."""
    params = plant.default_parameters
    depth = run.depth_ratio * params.draft
    t, motion = run.kinematics(params.length)
    shaft = self_propulsion_speed(run.speed, depth, params)
    columns = [motion[n] for n in INPUTS[:6]] + [np.zeros_like(t), np.full_like(t, shaft),
                                                  np.full_like(t, depth)]
    return t, np.column_stack(columns)


def fly_captive(fmu_path, runs, plant: Plant) -> list[dict]:
    """Forces (N, 3) of each run on a captive FMU, with the inputs and times."""
    results = []
    with FmuFile(fmu_path) as fmu_file:
        inputs, outputs = fmu_file.refs(INPUTS), fmu_file.refs(FORCES)
        with fmu_file.instance("pmm", logging=False) as instance:
            instance.initialise()
            for run in runs:
                t, rows = run_inputs(run, plant)
                forces = np.empty((len(t), 3))
                for k, row in enumerate(rows):
                    instance.fmu.setReal(inputs, list(row))
                    forces[k] = instance.fmu.getReal(outputs)
                results.append({"run": run, "time": t, "inputs": rows, "forces": forces})
    return results


def fourier(t: np.ndarray, signal: np.ndarray, w: float) -> tuple[float, float, float]:
    """(mean, sine, cosine) components over the whole periods sampled."""
    return (float(np.mean(signal)), float(2.0 * np.mean(signal * np.sin(w * t))),
            float(2.0 * np.mean(signal * np.cos(w * t))))


def linear_derivatives(flown: list[dict], length: float) -> dict:
    """Prime-system linear derivatives per (depth ratio, speed) from a flown matrix."""
    groups: dict = {}
    for result in flown:
        run = result["run"]
        U = run.speed
        key = f"hT{run.depth_ratio:g}_U{U / KNOT:.0f}kn"
        entry = groups.setdefault(key, {})
        force_scale = np.array([U * U * length ** 2, U * U * length ** 2, U * U * length ** 3])
        forces = result["forces"] / force_scale
        if run.kind == "pure_sway" and run.amplitude == 5 and run.frequency == 0.4:
            w = run.frequency * U / length
            y0 = U * math.tan(math.radians(run.amplitude)) / w
            for i, name in ((1, "Y"), (2, "N")):
                _, sine, cosine = fourier(result["time"], forces[:, i], w)
                entry[f"{name}_v"] = cosine / (y0 * w / U)
                entry[f"{name}_vdot"] = -sine / (y0 * w * w / (U * U / length))
        if run.kind == "pure_yaw" and run.amplitude == 5 and run.frequency == 0.4:
            w = run.frequency * U / length
            psi0 = math.radians(run.amplitude)
            for i, name in ((1, "Y"), (2, "N")):
                _, sine, cosine = fourier(result["time"], forces[:, i], w)
                entry[f"{name}_r"] = -sine / (psi0 * w * length / U)
                entry[f"{name}_rdot"] = -cosine / (psi0 * w * w * length ** 2 / (U * U))
        if run.kind == "static_drift" and abs(run.drift) == 2.5:
            entry.setdefault("_drift", {})[run.drift] = forces[0]
    for entry in groups.values():
        drift = entry.pop("_drift", {})
        if 2.5 in drift and -2.5 in drift:
            dv = 2.0 * math.sin(math.radians(2.5))  # v' from -2.5 to +2.5 deg is -2 sin(2.5)
            entry["Y_v_static"] = -(drift[2.5][1] - drift[-2.5][1]) / dv
            entry["N_v_static"] = -(drift[2.5][2] - drift[-2.5][2]) / dv
    return groups


def split_runs(flown: list[dict]) -> dict[str, list[dict]]:
    """Whole runs as training, validation and test sets (8:1:1 by position in the matrix)."""
    roles = {"train": [], "validation": [], "test": []}
    for index, result in enumerate(flown):
        role = "validation" if index % 10 == 4 else "test" if index % 10 == 9 else "train"
        roles[role].append(result)
    return roles


def stack(results: list[dict]) -> tuple[np.ndarray, np.ndarray]:
    return (np.concatenate([r["inputs"] for r in results]),
            np.concatenate([r["forces"] for r in results]))


def compare_forces(reference: list[dict], candidate: list[dict], roles: dict) -> dict:
    """Pooled correlation and NRMSE per split, and per dynamic test run, for X, Y, N."""
    by_name = {r["run"].name: c for r, c in zip(reference, candidate)}
    pooled = {}
    for role, results in roles.items():
        truth = np.concatenate([r["forces"] for r in results])
        guess = np.concatenate([by_name[r["run"].name]["forces"] for r in results])
        pooled[role] = {f: error_metrics(truth[:, i], guess[:, i]) for i, f in enumerate(FORCES)}
    per_run = {}
    for result in roles["test"]:
        if result["run"].kind == "static_drift":
            continue
        guess = by_name[result["run"].name]["forces"]
        per_run[result["run"].name] = {f: error_metrics(result["forces"][:, i], guess[:, i])
                                       for i, f in enumerate(FORCES)}
    return {"pooled": pooled, "test_runs": per_run}
