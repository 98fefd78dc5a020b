"""Native surrogate FMUs: the step graph translated to C and compiled with the FMI 2.0 C API (or
the FMI 3.0 one, ``fmi_version="3.0"``).

A native FMU needs neither Python nor onnxruntime on the host (no libpython to preload) and costs
microseconds per step. It is built from the same ONNX file as the Python FMU and behaves the same
way (:file:`runtime/native_surrogate.c` mirrors :mod:`vesselfmu.fmu_build.runtime.surrogate_slave`):
same modelDescription variables, sub-stepping, equilibrium start, envelope output, errors and FMU
state. Inside: ``binaries/linux64/<id>.so`` compiled here with the system C compiler (``$CC``, else
``cc``), the C sources in ``sources/`` (to recompile on another platform), the ONNX model and the
model card in ``resources/``.

Every native FMU (surrogates here, plants and captive models in :mod:`.native_plant`) is FMI 2.0
(:file:`runtime/fmi2_slave.h`) or, with ``fmi_version="3.0"``, FMI 3.0
(:file:`runtime/fmi3_slave.h`): the same slave source and variables, the same numbers; the
generated model.h names the shell (FMI_SHELL). An FMI 3.0 FMU's binaries/ folders are the FMI 3.0
platform tuples (:data:`.toolchains.FMI3_FOLDERS`), and its model identifier and instantiation
token differ from the FMI 2.0 FMU's (its shell is part of the hash, its identifier says ``fmi3``).
Compilers and platforms are :mod:`.toolchains`'.
"""

from __future__ import annotations

import hashlib
import json
import platform
import uuid
from pathlib import Path

from vesselfmu import version
from vesselfmu.plants import ConfigurationError, compiled
from vesselfmu.surrogates.model_metadata import CAPTIVE, SurrogateMetadata

from . import cards
from .archive import write_fmu
from .model_description import (DEFAULT_STEP_SIZE, DEFAULT_STOP_TIME, FMI_VERSIONS,
                                model_description_xml)
from .runtime import interface
from .toolchains import (BUILD_DESCRIPTION, DEFAULT_PLATFORMS, build_description,
                         compile_library, parse_precision, platform_binaries, platform_folder)
from .runtime.surrogate_slave import (DIVERGED_SLACK, ENVELOPE_ROUNDING, ENVELOPE_SLACK,
                                      MINIMUM_SPEED, parse_bound)

SLAVE_SOURCE = Path(interface.__file__).with_name("native_surrogate.c")
# The FMI 2.0 shell every native slave includes, and its FMI 3.0 twin.
FMI2_SHELL = SLAVE_SOURCE.with_name("fmi2_slave.h")
FMI3_SHELL = SLAVE_SOURCE.with_name("fmi3_slave.h")
FMI_SHELLS = {"2.0": FMI2_SHELL, "3.0": FMI3_SHELL}
# What a native FMU's model identifier says after its model: FMI 2.0 "native", 3.0 "native_fmi3".
IDENTIFIER_TAGS = {"2.0": "native", "3.0": "native_fmi3"}
ROLES = {"input": 0, "parameter": 1, "initial": 2, "setting": 3}
ROLE_OUTPUT = 4


def _c_string(text: str) -> str:
    return json.dumps(text)  # a JSON string of ASCII text is a valid C string literal


def _array(c_type: str, name: str, values) -> str:
    values = list(values)
    return f"static const {c_type} {name}[{max(1, len(values))}] = {{{', '.join(values) or '0'}}};"


def _bound(bound, actuator_names) -> tuple[str, str]:
    """(actuator index or -1, factor or constant) of a start bound, as C literals."""
    name, value = parse_bound(bound)
    return str(-1 if name is None else actuator_names.index(name)), repr(value)


def _bound_kind(bound) -> int:
    lower, strict = bound
    return 0 if lower is None else 1 if strict else 2


def parse_fmi_version(text) -> str:
    """The FMI version of a ``--fmi-version`` value: "2.0" for 2 or "2.0", "3.0" for 3 or "3.0";
    ConfigurationError naming the allowed ones."""
    version = {"2": "2.0", "3": "3.0"}.get(str(text).strip(), str(text).strip())
    if version not in FMI_VERSIONS:
        raise ConfigurationError(f"unknown FMI version {text!r}; allowed: 2 (2.0), 3 (3.0)")
    return version


# What a native surrogate's precision adds to its model card's runtime line.
PRECISION_NOTES = {"float64": "", "float32": "; the products by its weight matrices and tanh "
                   "layers in single precision, the rest in double"}


def shell_define(fmi_version: str) -> str:
    """model.h's line naming the shell the slave source includes (FMI_SHELL)."""
    return f"#define FMI_SHELL {_c_string(FMI_SHELLS[fmi_version].name)}"


def model_header(model: bytes, meta: SurrogateMetadata, variables, guid: str,
                 fmi_version: str = "2.0", precision: str = "float64") -> str:
    """model.h: the variable table, the vehicle layout, surrogate constants and the step graph
    translated in ``precision``; the shell for ``fmi_version``."""
    import onnx  # onnx and .onnx_to_c here: building a plant FMU imports no onnx (~1 s)

    from .onnx_to_c import translate

    index = {v.name: i for i, v in enumerate(variables)}
    inputs = [v.name for v in variables if v.role == "input"]
    vehicle = meta.vehicle
    states, features = vehicle["states"], vehicle["features"]
    actuator_names = list(meta.inputs["actuator"])
    actuators = meta.actuators
    envelope = meta.envelope
    parameters = {v.name for v in variables if v.role == "parameter"}
    roles = [ROLES.get(v.role, ROLE_OUTPUT) for v in variables]
    initial = vehicle["initial_conditions"]
    # The initial conditions of learned velocities: 0 when starting on the equilibrium.
    velocities = [c for c, state in initial.items() if state in vehicle.get("learned", ())]
    start = vehicle["start_actuators"]
    bounds = vehicle["input_bounds"]
    spreads = meta.spread_states
    watched = [n for n in vehicle.get("learned", ()) if n in features]
    bounds_of = {name: tuple(bound) for name, bound in vehicle.get("actuator_bounds",
                                                                      {}).items()}
    lows = [_bound(low, actuator_names) for _, low, _ in start.values()]
    highs = [_bound(high, actuator_names) for _, _, high in start.values()]
    lines = [
        "/* Generated by vesselfmu fmu_build.native: do not edit. */", shell_define(fmi_version),
        "#define ROLE_PARAMETER 1", f"#define ROLE_OUTPUT {ROLE_OUTPUT}",
        f"#define VARIABLE_COUNT {len(variables)}", f"#define ACTUATOR_COUNT {len(actuator_names)}",
        f"#define STATE_SIZE {len(states)}", f"#define INPUT_COUNT {len(inputs)}",
        f"#define FEATURE_COUNT {len(features)}", f"#define MODEL_GUID {_c_string(guid)}",
        f"#define MEMBERS {meta.member_count}",
        f"#define GRAPH_STATE {meta.member_count * len(states)}",
        f"#define GRAPH_FEATURES {meta.member_count * len(features)}",
        f"#define SPREAD_COUNT {len(spreads)}",
        f"#define WATCH_COUNT {len(watched)}", f"#define DIVERGED_SLACK {DIVERGED_SLACK!r}",
        f"#define ENVELOPE_SLACK {ENVELOPE_SLACK!r}",
        f"#define ENVELOPE_ROUNDING {ENVELOPE_ROUNDING!r}",
        f"#define MINIMUM_SPEED {float(vehicle.get('minimum_speed', MINIMUM_SPEED))!r}",
        f"#define MAX_STEP_VR {index[interface.MAX_STEP_NAME]}",
        f"#define SPEED_VR {index['speed']}",
        f"#define ENVELOPE_VR {index[interface.ENVELOPE_NAME]}",
        f"#define SURGE_VR {index['initial_surge_speed']}",
        f"#define EQUILIBRIUM_VR {index.get(interface.START_ON_EQUILIBRIUM, -1)}",
        f"#define VELOCITY_COUNT {len(velocities)}",
        f"#define INITIAL_COUNT {len(initial)}", f"#define START_COUNT {len(start)}",
        f"#define BOUND_COUNT {len(bounds)}", f"#define SPEED_COUNT {len(vehicle['speed_of'])}",
        _array("int", "INPUT_VR", (str(index[n]) for n in inputs)),
        _array("char *const", "INPUT_NAMES", (_c_string(n) for n in inputs)),
        _array("int", "STATE_VR", (str(index[n]) for n in states)),
        _array("int", "INITIAL_VR", (str(index[n]) for n in initial)),
        _array("int", "INITIAL_STATE", (str(states.index(n)) for n in initial.values())),
        _array("int", "VELOCITY_VR", (str(index[n]) for n in velocities)),
        _array("int", "START_STATE", (str(states.index(n)) for n in start)),
        _array("int", "START_INPUT", (str(inputs.index(c)) for c, _, _ in start.values())),
        _array("int", "START_LOW_INDEX", (i for i, _ in lows)),
        _array("double", "START_LOW_VALUE", (v for _, v in lows)),
        _array("int", "START_HIGH_INDEX", (i for i, _ in highs)),
        _array("double", "START_HIGH_VALUE", (v for _, v in highs)),
        _array("int", "BOUND_INPUT", (str(inputs.index(b["name"])) for b in bounds)),
        _array("double", "BOUND_LOWER", (repr(float(b["lower"])) for b in bounds)),
        _array("int", "BOUND_STRICT", (str(int(b["strict"])) for b in bounds)),
        _array("char *const", "BOUND_WHY", (_c_string(b["why"]) for b in bounds)),
        _array("int", "SPEED_STATE", (str(states.index(n)) for n in vehicle["speed_of"])),
        _array("int", "SPREAD_STATE", (str(states.index(n)) for n in spreads)),
        _array("int", "WATCH_STATE", (str(states.index(n)) for n in watched)),
        _array("int", "WATCH_FEATURE", (str(features.index(n)) for n in watched)),
        _array("int", "SPREAD_VR", (str(index[n + interface.SPREAD_SUFFIX]) for n in spreads)),
        _array("int", "ACTUATOR_VR", (str(index[n]) if n in parameters else "-1"
                                      for n in actuator_names)),
        _array("double", "ACTUATOR_DEFAULT", (repr(float(actuators[n])) for n in actuator_names)),
        _array("double", "START", (repr(float(v.start or 0.0)) for v in variables)),
        _array("int", "ROLE", map(str, roles)),
        # Lower bound of each parameter: kind 0 none, 1 "> LOWER", 2 ">= LOWER".
        _array("int", "PARAMETER_BOUND", (str(_bound_kind(bounds_of.get(v.name, (0.0, True))))
                                          for v in variables)),
        _array("double", "PARAMETER_LOWER", (repr(float(bounds_of.get(v.name, (0.0, True))[0]
                                                        or 0.0)) for v in variables)),
        _array("int", "IS_BOOLEAN", (str(int(v.value_type == interface.BOOLEAN))
                                     for v in variables)),
        _array("char *const", "VARIABLE_NAMES", (_c_string(v.name) for v in variables)),
        _array("char *const", "FEATURE_NAMES", (_c_string(n) for n in features)),
        _array("double", "ENVELOPE_LOW", (repr(float(envelope[n][0])) for n in features)),
        _array("double", "ENVELOPE_HIGH", (repr(float(envelope[n][1])) for n in features)),
        "", translate(onnx.load_from_string(model), precision=precision)]
    return "\n".join(lines)


STEP_SOURCE = "compiled_step/step_graph.c"


def compiled_step_resources(model: bytes) -> tuple[dict[str, bytes], dict]:
    """The step graph compiled for this machine, for a pythonfmu surrogate FMU to call through
    ctypes (:mod:`vesselfmu.fmu_build.runtime.step_graph`): (resources/ members: the C source and
    the library, the config entry). ConfigurationError when there is no C compiler or this is not
    64-bit Linux."""
    from .onnx_to_c import (  # (onnx)
        LIBRARY_ADVANCE, LIBRARY_DIGEST, LIBRARY_FUNCTION, library_source)

    folder = platform_folder()
    digest = hashlib.sha256(model).hexdigest()
    source, sizes = library_source(model, digest)
    library = f"compiled_step/{folder}/step_graph.so"
    members = {STEP_SOURCE: source.encode(),
               library: compile_library({"step_graph.c": source.encode()}, "step_graph.so",
                                        main="step_graph.c", what="the compiled step graph")}
    entry = {"function": LIBRARY_FUNCTION, "advance": LIBRARY_ADVANCE,
             "digest_symbol": LIBRARY_DIGEST,
             "model_sha256": digest, "sizes": sizes, "source": STEP_SOURCE,
             "libraries": {folder: {"path": library, "machine": platform.machine()}}}
    return members, entry


def build_native_surrogate_fmu(model: bytes, meta: SurrogateMetadata, output,
                               force: bool = False, platforms=DEFAULT_PLATFORMS,
                               progress=None, fmi_version: str = "2.0",
                               precision: str = "float64") -> Path:
    """Build the native FMU of a dynamic surrogate (ONNX bytes and metadata) at ``output``, with
    binaries for ``platforms`` (those whose compiler is here; ``progress`` says which not), as
    FMI ``fmi_version`` ("2.0" or "3.0", :func:`parse_fmi_version`), the step graph in
    ``precision`` (:func:`parse_precision`)."""
    fmi_version = parse_fmi_version(fmi_version)
    precision = parse_precision(precision)
    if meta.kind == CAPTIVE:
        raise ConfigurationError("native FMUs are built for dynamic surrogates only; build "
                                 "force (captive) surrogates without --native")
    platform_folder()
    plant = meta.imitated_plant()
    params = meta.plant_parameters(plant)
    variables = interface.surrogate_variables(plant, params, meta.member_count,
                                              meta.spread_states)
    name = meta.identifier["name"]
    release = version()
    shell_path = FMI_SHELLS[fmi_version]
    slave, shell = SLAVE_SOURCE.read_bytes(), shell_path.read_bytes()
    # The shell is hashed: an FMI 3.0 FMU's identifier and token differ from the 2.0 FMU's.
    # float64 adds nothing: the FMUs built before the option keep their identifiers.
    tag = "" if precision == "float64" else precision
    digest = hashlib.sha256(model + slave + shell + release.encode() + tag.encode()).hexdigest()
    guid = str(uuid.UUID(digest[:32]))
    model_identifier = (f"vesselfmu_{plant.name}_{name.replace('-', '_')}_"
                        f"{IDENTIFIER_TAGS[fmi_version]}_{digest[:12]}")
    header = model_header(model, meta, variables, guid, fmi_version, precision).encode()
    sources = {SLAVE_SOURCE.name: slave, shell_path.name: shell, "model.h": header}
    card = cards.surrogate_card(meta, plant, params,
                                f"none: compiled C (FMI {fmi_version} API and the translated "
                                f"step graph{PRECISION_NOTES[precision]}), libc and libm only")
    return package_native(
        model_identifier=model_identifier, guid=guid,
        model_name=f"vesselfmu {name} surrogate of {plant.name} (native)",
        description=f"{card['title']} (native)", variables=variables, sources=sources,
        main=SLAVE_SOURCE.name, card=card, resources={"resources/model.onnx": model},
        output=output, force=force, platforms=platforms, progress=progress,
        what=f"the native {name} surrogate FMU", fmi_version=fmi_version)


def package_native(*, model_identifier: str, guid: str, model_name: str, description: str,
                   variables, sources: dict[str, bytes], main: str, card: dict,
                   resources: dict[str, bytes], output, force: bool, platforms, progress,
                   what: str, direct_feedthrough: bool = False,
                   fmi_version: str = "2.0") -> Path:
    """Compile ``sources`` for ``platforms`` and write the native FMU of ``fmi_version``
    atomically: the modelDescription, the binaries, ``sources/`` with its buildDescription.xml,
    the model card and ``resources``."""
    binaries = platform_binaries(sources, model_identifier, main, what, platforms, progress,
                                 fmi_version)
    built = sorted({name.split("/")[1] for name in binaries})
    release = version()
    card = {**card, "model_identifier": model_identifier, "vesselfmu_version": release,
            "platforms": built, "fmi_version": fmi_version,
            "runtime": f"native C ({', '.join(built)}; sources in sources/)"}
    xml = model_description_xml(
        model_identifier=model_identifier, model_name=model_name, description=description,
        guid=guid, version=release, variables=variables, step_size=DEFAULT_STEP_SIZE,
        stop_time=DEFAULT_STOP_TIME, direct_feedthrough=direct_feedthrough,
        needs_execution_tool=False, source_files=(main,), fmi_version=fmi_version)
    members = {"modelDescription.xml": xml, **binaries, **resources, **cards.card_members(card)}
    members.update({f"sources/{name}": data for name, data in sources.items()})
    members[f"sources/{BUILD_DESCRIPTION}"] = build_description(model_identifier, main)
    return write_fmu(members, output, force)


PLANT_LIBRARY = "compiled_plant"


def compiled_plant_resources(plant) -> tuple[dict[str, bytes], dict]:
    """The plant's C equations compiled for this machine, for a pythonfmu plant FMU to step
    through ctypes (:mod:`vesselfmu.fmu_build.runtime.compiled_plant`): (resources/ members: the
    C sources and the library, the config entry). ConfigurationError when the plant has no C
    version, there is no C compiler or this is not 64-bit Linux."""
    folder = platform_folder()
    sources = compiled.sources(plant)
    library = f"{PLANT_LIBRARY}/{folder}/plant.so"
    members = {f"{PLANT_LIBRARY}/sources/{name}": data for name, data in sources.items()}
    members[library] = compile_library(sources, "plant.so", main=compiled.LIBRARY_SOURCE,
                                       what=f"the C plant {plant.name}")
    entry = {"digest": compiled.digest(sources),
             "sizes": {"states": len(plant.states), "inputs": len(plant.inputs),
                       "derived": len(plant.derived)},
             "libraries": {folder: {"path": library, "machine": platform.machine()}}}
    return members, entry
