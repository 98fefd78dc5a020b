"""Step cost of the plant and surrogate FMUs, side by side in one run, against FMUs whose step
does nothing; the step graph's evaluators alone; and the main job's wall time.

    python -m benchmarks.bench_foundation [--skip-main-job] [--output ...]

fmpy loop (what the validation harness does): setReal of the rudder, doStep of 0.1 s, getReal
of the nine surface-vessel outputs, each step timed on its own; REPEATS runs of STEPS steps per
FMU, interleaved over the FMUs so that a busy moment of the machine hits them all alike. Per
FMU: mean, p50, p99 and max of the step latency, and the mean over the floor of its kind (the
empty pythonfmu FMU, a pythonfmu slave with the same variables whose do_step returns at once;
for native FMUs, a native surrogate FMU whose fmi2DoStep returns at once). Native FMUs also in
the C master of the host tests (its own timing of SetReal, DoStep and GetReal). Then one call
of the step graph by each evaluator: onnxruntime, the compiled C through ctypes (what the
pythonfmu surrogate FMU runs), and numpy with one operation per node
(:mod:`benchmarks.numpy_step_graph`), each checked against onnxruntime first. Models: the main
job's default identifier (abkowitz), an mlp-lbfgs (64, 64) and an abkowitz ensemble of five,
trained on the main job's dataset (30,000 samples of ``random``: the regression's terms, and
so its graph, are the main job's; the network for ten epochs only, its graph that of any
(64, 64) network); the (64, 64) network also as a native FMU in single precision
(``--precision float32``), with how far its 10/10 zig-zag departs from the double one. The
tanker plant three ways: pythonfmu stepping its compiled C equations (the default), pythonfmu
on the Python plant, and native.
"""

from __future__ import annotations

import argparse
import hashlib
import math
import platform
import re
import statistics
import tempfile
import textwrap
import time
import zipfile
from pathlib import Path

import numpy as np
import onnx
from onnx.inliner import inline_local_functions
from pythonfmu import FmuBuilder

from vesselfmu.fmu_build import native, toolchains
from vesselfmu.fmu_build.builder import build_plant_fmu, build_surrogate_fmu
from vesselfmu.fmu_build.runtime.step_graph import CompiledStepGraph, OnnxStepGraph
from vesselfmu.pipelines.main_job import run_main_job
from vesselfmu.surrogates.datasets import make_dataset
from vesselfmu.surrogates.fmu_runner import FmuFile
from vesselfmu.surrogates.training import save, train_surrogate
from vesselfmu.validation.cosim import (SURFACE_VESSEL_INPUTS, SURFACE_VESSEL_OUTPUTS,
                                       ScenarioRunner)
from vesselfmu.validation.scenarios import ZigZag

from benchmarks.numpy_step_graph import numpy_step
from benchmarks.results_file import record_output, write_results
from tests.host_drivers import compile_master, run_c_master

STEPS = 12_000
STEP = 0.1
REPEATS = 3
C_MASTER_STEPS = 36_000
GRAPH_CALLS = 2000
PYTHONFMU_FLOOR = "empty pythonfmu FMU (floor)"
PLANT = "tanker plant (pythonfmu, compiled plant)"
NATIVE_PLANT = "tanker plant (native)"
NATIVE_FLOOR = "empty native FMU (native floor)"
NETWORK = "mlp-lbfgs (64, 64)"
SINGLE = f"{NETWORK} (native, float32)"
GOALS = {"pythonfmu surrogate": 2.0, "plant": 3.0, "native in fmpy": 1.2,
         "native in the C master [us]": 2.0, "p99 / p50": 3.0,
         "native plant in the C master [us]": 2.0}

EMPTY_SLAVE = textwrap.dedent('''
    """Empty pythonfmu slave with the surface-vessel variables: the per-step floor."""
    from pythonfmu import Fmi2Causality, Fmi2Slave, Real

    INPUTS = {inputs!r}
    OUTPUTS = {outputs!r}

    # pythonfmu 0.7.0 releases one unowned reference to this namespace per instantiation.
    if "_KEEP" not in globals():
        _KEEP = [globals()] * 1000


    class emptyslave(Fmi2Slave):
        def __init__(self, **kwargs):
            super().__init__(**kwargs)
            for name in INPUTS + OUTPUTS:
                setattr(self, name, 0.0)
                causality = Fmi2Causality.input if name in INPUTS else Fmi2Causality.output
                self.register_variable(Real(name, causality=causality))

        def do_step(self, current_time, step_size):
            return True
''')


def build_empty_fmu(folder: Path) -> Path:
    script = folder / "emptyslave.py"
    script.write_text(EMPTY_SLAVE.format(inputs=SURFACE_VESSEL_INPUTS,
                                         outputs=SURFACE_VESSEL_OUTPUTS))
    return Path(FmuBuilder.build_FMU(script, dest=folder))


def build_empty_native_fmu(native_fmu: Path, target: Path) -> Path:
    """``native_fmu`` recompiled from its own sources/ with fmi2DoStep returning at once."""
    with zipfile.ZipFile(native_fmu) as archive:
        members = {name: archive.read(name) for name in archive.namelist()}
    sources = {name.removeprefix("sources/"): data for name, data in members.items()
               if name.startswith("sources/")}
    shell = sources[native.FMI2_SHELL.name].decode()
    shell, count = re.subn(r"(fmi2DoStep\([^)]*\) \{\n    \(void\)no_set_prior;)",
                           r"\1\n    (void)c; (void)current_time; (void)step; return 0;", shell)
    assert count == 1, "fmi2DoStep of the native shell not found"
    sources[native.FMI2_SHELL.name] = shell.encode()
    library = next(name for name in members if name.startswith("binaries/linux64/"))
    members[library] = toolchains.compile_library(sources, Path(library).name,
                                                   native.SLAVE_SOURCE.name)
    members = {name: data for name, data in members.items()
               if not name.startswith("binaries/") or name == library}
    with zipfile.ZipFile(target, "w", zipfile.ZIP_DEFLATED) as archive:
        for name, data in members.items():
            archive.writestr(name, data)
    return target


def fixed_start(names) -> dict:
    """A fixed start at 7 m/s, whatever the model's equilibrium (an FMU with the variables)."""
    if "initial_surge_speed" not in names:
        return {}
    return {"initial_surge_speed": 7.0, "start_on_equilibrium": False}


def step_latencies(fmus: dict, folder: Path) -> dict:
    """Per FMU, every step's latency [us] (setReal, doStep, getReal), REPEATS runs each."""
    commands = 0.3 * np.sin(np.arange(STEPS) * STEP * 2 * math.pi / 600.0)
    latencies = {name: [] for name in fmus}
    files = {name: FmuFile(path, folder / f"{Path(path).stem}-unzipped")
             for name, path in fmus.items()}
    try:
        for repeat in range(REPEATS):
            for name, fmu_file in files.items():
                outputs = fmu_file.refs(SURFACE_VESSEL_OUTPUTS)
                rudder = fmu_file.refs(["rudder_command"])
                timer = time.perf_counter_ns
                times = np.empty(STEPS)
                with fmu_file.instance(f"bench{repeat}", logging=False) as instance:
                    instance.initialise(fixed_start(fmu_file.references))
                    fmu = instance.fmu
                    for k in range(STEPS):
                        started = timer()
                        fmu.setReal(rudder, [float(commands[k])])
                        fmu.doStep(currentCommunicationPoint=k * STEP, communicationStepSize=STEP)
                        fmu.getReal(outputs)
                        times[k] = timer() - started
                latencies[name].append(times / 1e3)
    finally:
        for fmu_file in files.values():
            fmu_file.close()
    return latencies


def c_master_microseconds(master: Path, fmu: Path, folder: Path) -> float:
    """The C master's own timing of SetReal, DoStep and GetReal per step [us] (median of 3)."""
    sequence = [(STEP, {"rudder_command": 0.3 * math.sin(k * STEP * 2 * math.pi / 600.0)})
                for k in range(C_MASTER_STEPS)]
    timings = []
    for repeat in range(3):
        _, seconds = run_c_master(master, fmu, fixed_start({"initial_surge_speed"}), sequence,
                                  ["u", "psi"], folder / f"master-{fmu.stem}-{repeat}")
        timings.append(seconds / C_MASTER_STEPS * 1e6)
    return statistics.median(timings)


def single_precision_departure(double: Path, single: Path) -> dict:
    """max|single - double| / max|double| per channel over a 10/10 zig-zag to starboard flown on
    the network's float64 and float32 native FMUs (the cost of single precision)."""
    scenario = ZigZag(rudder=10.0, heading=10.0, side="starboard")
    runs = []
    for path in (double, single):
        with ScenarioRunner(path) as runner:
            runs.append(runner.run(scenario).series)
    return {name: float(np.max(np.abs(runs[1][name] - runs[0][name]))
                        / np.max(np.abs(runs[0][name])))
            for name in ("u", "v", "r", "x", "y", "psi")}


def graph_microseconds(model: bytes, folder: Path) -> dict:
    """One call of the step graph [us, median] by each evaluator, after checking each against
    onnxruntime on the same inputs."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "model.onnx").write_bytes(model)
    members, entry = native.compiled_step_resources(model)
    for name, data in members.items():
        (folder / name).parent.mkdir(parents=True, exist_ok=True)
        (folder / name).write_bytes(data)
    library = entry["libraries"][toolchains.platform_folder()]["path"]
    compiled = CompiledStepGraph(str(folder / library), entry["function"], entry["advance"],
                                 entry["digest_symbol"], hashlib.sha256(model).hexdigest(),
                                 entry["sizes"])
    onnxruntime = OnnxStepGraph(str(folder), "model.onnx")
    by_numpy = numpy_step(onnx.load_from_string(model))
    state_size, command_size, _, actuator_size = entry["sizes"][:4]
    state = np.tile([8.0, 0.1, 0.001, 0.0, 0.0, 0.0, 0.1, 80.0], state_size // 8)
    command, actuator = np.array([0.2, 80.0, 100.0][:command_size]), np.ones(actuator_size)
    reference = [np.array(a) for a in onnxruntime.run(state, command, 0.1, actuator)]
    numpy_inputs = (state[None, :], command[None, :], np.array([[0.1]]), actuator[None, :])
    evaluators = {"onnxruntime": lambda: onnxruntime.run(state, command, 0.1, actuator),
                  "compiled C (ctypes)": lambda: compiled.run(state, command, 0.1, actuator),
                  "numpy, one operation per node": lambda: by_numpy(*numpy_inputs)}
    timings = {}
    for name, evaluate in evaluators.items():
        for got, expected in zip(evaluate(), reference):
            np.testing.assert_allclose(np.ravel(got), expected, rtol=1e-12,
                                       atol=1e-12 * np.max(np.abs(expected)))
        samples = []
        for _ in range(GRAPH_CALLS):
            started = time.perf_counter_ns()
            evaluate()
            samples.append(time.perf_counter_ns() - started)
        timings[name] = statistics.median(samples) / 1e3
    inlined = inline_local_functions(onnx.load_from_string(model))
    return {"nodes": sum(node.op_type != "Constant" for node in inlined.graph.node),
            "us": timings}


def summary(samples: list) -> dict:
    every = np.concatenate(samples)
    return {"mean_us": float(every.mean()), "p50_us": float(np.percentile(every, 50)),
            "p99_us": float(np.percentile(every, 99)), "max_us": float(every.max()),
            "run_means_us": [float(s.mean()) for s in samples]}


def train_models(folder: Path) -> dict:
    """The benchmark's surrogates as ONNX bytes."""
    data = make_dataset("random", samples=30000)
    models = {}
    for name, identifier, hyper, ensemble in (
            ("abkowitz", "abkowitz", {}, 1), (NETWORK, "mlp-lbfgs",
                                               {"hidden": (64, 64), "max_epochs": 10}, 1),
            ("abkowitz ensemble of 5", "abkowitz", {}, 5)):
        trained = train_surrogate(identifier, data, hyper_parameters=hyper, ensemble=ensemble)
        path = folder / f"{identifier}-{ensemble}.onnx"
        save(trained, path)
        models[name] = path.read_bytes()
    return models


def main(argv=None) -> dict:
    record_output()
    arguments = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    arguments.add_argument("--output", default="benchmarks/results/foundation.json")
    arguments.add_argument("--skip-main-job", action="store_true")
    options = arguments.parse_args(argv)
    results = {"machine": platform.platform(), "python": platform.python_version(),
               "steps": STEPS, "repeats": REPEATS, "step_s": STEP, "goals": GOALS}
    with tempfile.TemporaryDirectory(prefix="vesselfmu-bench-") as temporary:
        folder = Path(temporary)
        models = train_models(folder)
        fmus = {PYTHONFMU_FLOOR: build_empty_fmu(folder),
                PLANT: build_plant_fmu("tanker", folder / "tanker.fmu"),
                "tanker plant (pythonfmu, Python plant)": build_plant_fmu(
                    "tanker", folder / "tanker_python.fmu", compiled_plant=False)}
        natives = {NATIVE_PLANT: build_plant_fmu("tanker", folder / "tanker_native.fmu",
                                                 native=True)}
        for name, model in models.items():
            stem = re.sub(r"\W+", "_", name)
            fmus[f"{name} (pythonfmu, compiled step)"] = build_surrogate_fmu(
                model, folder / f"{stem}.fmu")
            if "ensemble" not in name:  # 2-3 ms a step: a minute per run; the ratio is known
                fmus[f"{name} (pythonfmu, onnxruntime)"] = build_surrogate_fmu(
                    model, folder / f"{stem}_ort.fmu", compiled_step=False)
            natives[f"{name} (native)"] = build_surrogate_fmu(
                model, folder / f"{stem}_native.fmu", native=True)
        natives[SINGLE] = build_surrogate_fmu(models[NETWORK], folder / "network_single.fmu",
                                              native=True, precision="float32")
        natives[NATIVE_FLOOR] = build_empty_native_fmu(natives[f"{NETWORK} (native)"],
                                                       folder / "empty_native.fmu")
        results["float32_departure"] = single_precision_departure(
            natives[f"{NETWORK} (native)"], natives[SINGLE])
        latencies = step_latencies({**fmus, **natives}, folder)
        results["fmpy_loop"] = {name: summary(samples) for name, samples in latencies.items()}
        master = compile_master(folder)
        results["c_master_us_per_step"] = {name: c_master_microseconds(master, Path(path),
                                                                       folder)
                                           for name, path in natives.items()}
        results["step_graph_call"] = {name: graph_microseconds(model, folder / re.sub(
            r"\W+", "_", name)) for name, model in models.items()}
        if not options.skip_main_job:
            started = time.perf_counter()
            run_main_job(output=folder / "job", progress=lambda text: None)
            results["main_job_wall_time_s"] = time.perf_counter() - started
    report(results)
    write_results(results, options.output)
    return results


def report(results: dict) -> None:
    loop = results["fmpy_loop"]
    print(f"fmpy loop, {REPEATS} x {STEPS} steps of {STEP:g} s per FMU, interleaved")
    print(f"{'FMU':50s} {'mean':>7s} {'p50':>7s} {'p99':>7s} {'max':>8s} {'p99/p50':>8s} "
          f"{'x floor':>8s} {'(p50)':>6s}   [us]")
    for name, row in loop.items():
        floor = loop[NATIVE_FLOOR if "native" in name else PYTHONFMU_FLOOR]
        row["over_floor"] = row["mean_us"] / floor["mean_us"]
        row["p50_over_floor_p50"] = row["p50_us"] / floor["p50_us"]
        print(f"{name:50s} {row['mean_us']:7.1f} {row['p50_us']:7.1f} {row['p99_us']:7.1f} "
              f"{row['max_us']:8.0f} {row['p99_us'] / row['p50_us']:8.2f} "
              f"{row['over_floor']:8.2f} {row['p50_over_floor_p50']:6.2f}")
    print("\nnative FMUs in the C master (SetReal, DoStep, GetReal) [us per step]")
    for name, value in results["c_master_us_per_step"].items():
        print(f"  {name:46s} {value:7.2f}")
    print("\none call of the step graph [us, median]; onnxruntime per node of the graph")
    for name, row in results["step_graph_call"].items():
        figures = ", ".join(f"{k} {v:.1f}" for k, v in row["us"].items())
        row["onnxruntime_us_per_node"] = row["us"]["onnxruntime"] / row["nodes"]
        print(f"  {name} ({row['nodes']} nodes): {figures}; "
              f"{row['onnxruntime_us_per_node']:.2f} us per node")
    default = "abkowitz (pythonfmu, compiled step)"
    goals = {"main job's surrogate (abkowitz) over the pythonfmu floor":
             (loop[default]["over_floor"], GOALS["pythonfmu surrogate"]),
             "tanker plant (compiled plant) over the pythonfmu floor":
             (loop[PLANT]["over_floor"], GOALS["plant"]),
             "native (64, 64) over the native floor in fmpy":
             (loop[f"{NETWORK} (native)"]["over_floor"], GOALS["native in fmpy"]),
             "native (64, 64) in the C master [us]":
             (results["c_master_us_per_step"][f"{NETWORK} (native)"],
              GOALS["native in the C master [us]"]),
             "native (64, 64), float32, over the native floor in fmpy":
             (loop[SINGLE]["over_floor"], GOALS["native in fmpy"]),
             "native (64, 64), float32, in the C master [us]":
             (results["c_master_us_per_step"][SINGLE], GOALS["native in the C master [us]"]),
             "worst p99 / p50 over the FMUs":
             (max(r["p99_us"] / r["p50_us"] for r in loop.values()), GOALS["p99 / p50"]),
             "native tanker plant in the C master [us] (issue 22)":
             (results["c_master_us_per_step"][NATIVE_PLANT],
              GOALS["native plant in the C master [us]"])}
    print("\ngoals (issues 21 and 22)")
    for name, (value, goal) in goals.items():
        print(f"  {name:58s} {value:7.2f}  goal <= {goal:g}: "
              f"{'met' if value <= goal else 'not met'}")
    results["goal_figures"] = {name: {"value": v, "goal": g, "met": v <= g}
                               for name, (v, g) in goals.items()}
    departure = ", ".join(f"{k} {v:.1e}" for k, v in results["float32_departure"].items())
    print(f"\nfloat32 against float64 native (64, 64), 10/10 zig-zag, max|e| / max|y|: "
          f"{departure}")
    if "main_job_wall_time_s" in results:
        print(f"\nmain job (vesselfmu run, tanker): {results['main_job_wall_time_s']:.1f} s wall")


if __name__ == "__main__":
    main()
