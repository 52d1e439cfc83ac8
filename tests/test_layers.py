"""The architecture's promises: one-way layers, the plugin registry, typed errors,
batch keys from field metadata, the JSON Schema, shipped configs and packaging."""

from __future__ import annotations

import ast
import json
import subprocess
import sys
import tomllib
from dataclasses import replace
from pathlib import Path
from typing import Literal  # noqa: F401 - the test schema classes' hints

import jsonschema
import pytest

from pumactl import spec
from pumactl.app import validation
from pumactl.batch import runner
from pumactl.spec import FieldError, registry, shipped
from pumactl.spec.schema import Joint3, batch_key  # noqa: F401 - Joint3: a hint

from .conftest import CONFIGS, ROOT

CORE = ("spec", "plant", "control", "sim", "analysis", "batch", "io")


def _imports(path: Path) -> set[str]:
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module)
    return names


@pytest.mark.parametrize("layer", CORE)
def test_no_core_module_imports_hdl_gen(layer):
    # The grep-level truth behind the import-linter contract (pyproject.toml).
    for path in (ROOT / "pumactl" / layer).rglob("*.py"):
        bad = {n for n in _imports(path) if n == "hdl_gen" or n.startswith("hdl_gen.")}
        assert not bad, f"{path.relative_to(ROOT)} imports {bad}"


def test_import_contracts_hold():
    # lint-imports is installed with the dev extra; CI runs it too.
    out = subprocess.run(["lint-imports"], cwd=ROOT, capture_output=True, text=True, check=False)
    assert out.returncode == 0, out.stdout[-2000:]


def test_the_hdl_plugin_arrives_through_the_registry():
    names = [p.name for p in registry.plugins()]
    assert "hdl_gen" in names
    assert "hdl" in registry.sections() and "fixed" in registry.arithmetics()
    s = spec.from_dict({})
    assert type(s.hdl).__name__ == "HdlSpec" and s.hdl.word_length == 18  # defaults
    with pytest.raises(AttributeError, match="no attribute or section 'nope'"):
        _ = s.nope


def test_a_registered_plugin_adds_a_section_and_an_arithmetic(monkeypatch):
    from pumactl.spec.schema import Schema, option, positive, schema

    @schema
    class Extra(Schema):
        gain: float = option(1.0, check=positive, doc="a test gain")

    made = []

    def factory(specs, *, model, tuner, sections):
        made.append(sections["extra"].gain)
        raise RuntimeError("built")

    monkeypatch.setattr(registry, "_registered", [])
    monkeypatch.setattr(registry, "_loaded", None)
    registry.register(registry.Plugin("test", sections={"extra": Extra},
                                      arithmetics={"exotic": factory}))
    s = spec.from_dict({"extra": {"gain": 2.5},
                        "controller": {"type": "fuzzy_smc", "arithmetic": "exotic"}})
    assert s.extra.gain == 2.5
    assert spec.resolved_dict(s)["extra"] == {"gain": 2.5}
    with pytest.raises(spec.ConfigError, match=r"extra\.gain: must be positive"):
        spec.from_dict({"extra": {"gain": -1}})
    with pytest.raises(RuntimeError, match="built"):
        runner.build(s)
    assert made == [2.5]
    monkeypatch.setattr(registry, "_loaded", None)


def test_a_registered_controller_type_is_read_built_and_described_as_a_core_one(monkeypatch):
    """A plugin's controller type goes through the same table as the core's: the schema
    reads and checks it by key, validate and the JSON Schema know it, control.make
    builds it; a type already taken is refused with a warning, the core's kept."""
    from pumactl import control
    from pumactl.spec.schema import PER_RUN, json_schema, option, positive, schema

    @schema
    class HoldSpec(spec.ControllerBase):
        """A test law: tau = -gain * e."""

        type: Literal["hold"] = "hold"
        gain: Joint3 = option((5.0, 5.0, 5.0), check=positive, doc="N m/rad", batch=PER_RUN)

    @schema
    class ImpostorSpec(spec.ControllerBase):
        type: Literal["smc"] = "smc"

    class Hold(control.SampledController):
        def __init__(self, *, gain, **base):
            super().__init__(**base)
            self.gain = gain

        def law(self, q, qd, e, edot, qd_d, qdd_d):
            return control.ControlOutput(-self.gain * e, edot)

    monkeypatch.setattr(registry, "_registered", [])
    monkeypatch.setattr(registry, "_loaded", None)
    registry.register(registry.Plugin("test", controllers=(
        registry.ControllerType(HoldSpec, lambda specs, gains, base: Hold(**gains("gain"),
                                                                          **base)),
        registry.ControllerType(ImpostorSpec, lambda *a: None))))
    with pytest.warns(registry.PluginWarning, match="'smc' is already registered"):
        kinds = registry.controller_types()
    assert list(kinds)[0] == "boundary_layer" and kinds["smc"].spec is spec.SmcSpec
    s = spec.from_dict({"controller": {"type": "hold", "gain": [1, 2, 3]}})
    assert s.controller.gain == (1.0, 2.0, 3.0)
    with pytest.raises(spec.ConfigError, match=r"controller\.gain: must be positive"):
        spec.from_dict({"controller": {"type": "hold", "gain": -1}})
    with pytest.raises(spec.ConfigError, match=r"controller\.K: is not a key of type 'hold'"):
        spec.from_dict({"controller": {"type": "hold", "K": 3}})
    with pytest.raises(spec.ConfigError, match="must be one of 'boundary_layer'.*'hold'"):
        spec.from_dict({"controller": {"type": "nope"}})
    variants = json_schema(spec.Scenario)["properties"]["controller"]["anyOf"]
    assert {"const": "hold", "description": "selects the variant"} in [
        v["properties"]["type"] for v in variants]
    made = control.make([s.controller, s.controller], runner.build(s).model)
    assert isinstance(made, Hold) and made.gain.shape == (2, 3)
    result = runner.run_scenario(spec.from_dict({"controller": {"type": "hold"},
                                                 "sim": {"duration": 0.05}}))
    assert result.result.status[0] == "ok"
    monkeypatch.setattr(registry, "_loaded", None)


def test_the_lane_loop_template_reads_only_names_its_module_defines():
    """The kernel's loop is generated from lane_loop's source and imports the names it
    reads from lane_loop's module: each must be there (lane_loop itself never runs, so
    nothing else would notice a missing import before numba compiles the text), and the
    generated module hashes the compiled modules they come from."""
    from pumactl.control.lane_laws import BOUNDARY_LAYER_LANES
    from pumactl.sim.kernel import loop

    names = loop.template_names()
    assert {"gather_gains", "rk4_period_lanes", "terms_lanes", "record_lane"} <= set(names)
    assert not set(names) & {"law_init", "law_step", "law_record", "range"}
    missing = [n for n in names if not hasattr(loop, n)]
    assert missing == [], missing
    text = loop.loop_source(BOUNDARY_LAYER_LANES)
    assert f"from pumactl.sim.kernel.loop import {', '.join(names)}" in text


def test_cross_field_errors_are_typed_with_the_full_key_path():
    with pytest.raises(spec.ConfigError) as info:
        spec.from_dict({"controller": {"tuning": {"alpha_min": 1.5}}}, "f.yaml")
    err = info.value
    assert (err.source, err.key) == ("f.yaml", "controller.tuning.alpha_min")
    assert err.problem == "the clamp [alpha_min, alpha_max] must contain 1"
    # inside, the check raised a FieldError object (key relative to its section), which
    # pydantic keeps as an object; the loader reads its fields, never its text
    from pydantic import ValidationError

    with pytest.raises(ValidationError) as raw:
        spec.TuningSpec(alpha_min=1.5)
    inner = raw.value.errors()[0]["ctx"]["error"]
    assert isinstance(inner, FieldError)
    assert (inner.key, inner.problem) == ("alpha_min", err.problem)


def test_batch_key_comes_from_field_metadata():
    base = spec.from_dict({"controller": {"type": "boundary_layer"}})
    same = [replace(base, seed=7, name="other"),
            spec.from_dict({"controller": {"K": 300, "lambda": [30, 60, 60]}, "seed": 3}),
            spec.from_dict({"trajectory": {"final": [0.5, 0.2, 0.1]}}),
            spec.from_dict({"plant": {"uncertainty": {"mode": "corner"}}})]
    for s in same:
        assert batch_key(s) == batch_key(base), s
    differ = [spec.from_dict({"sim": {"duration": 5}}),
              spec.from_dict({"controller": {"type": "smc"}}),
              spec.from_dict({"controller": {"rate": 500}}),
              spec.from_dict({"plant": {"torque_limit": 50}}),
              spec.from_dict({"trajectory": {"type": "sine"}}),
              spec.from_dict({"metrics": {"cutoff": 20}})]
    for s in differ:
        assert batch_key(s) != batch_key(base), s
    # a per-run value is stacked, the presence of a limit is shared
    a, b = (spec.from_dict({"plant": {"torque_limit": x}}) for x in (50, 80))
    assert batch_key(a) == batch_key(b)


def _shipped_yaml() -> list[Path]:
    return sorted(CONFIGS.rglob("*.yaml"))


@pytest.mark.parametrize("path", _shipped_yaml(), ids=lambda p: p.relative_to(CONFIGS).as_posix())
def test_every_shipped_yaml_validates_against_the_json_schema(path):
    data = spec.read_yaml(path)
    kind = ("tune" if validation.is_tune(data) else
            "sweep" if validation.is_sweep(data) else "scenario")
    jsonschema.validate(data, spec.json_schema(kind))


def test_the_json_schema_rejects_what_the_loader_rejects():
    schema = spec.json_schema("scenario")
    jsonschema.Draft202012Validator.check_schema(schema)
    for bad in ({"controller": {"K": -1}}, {"controler": {}}, {"sim": {"engine": "gpu"}},
                {"controller": {"type": "smc", "lambda": []}}, {"hdl": {"word_length": 2}}):
        with pytest.raises(jsonschema.ValidationError):
            jsonschema.validate(bad, schema)


@pytest.mark.parametrize("path", _shipped_yaml(), ids=lambda p: p.relative_to(CONFIGS).as_posix())
def test_validate_takes_every_shipped_config(path):
    lines = validation.validate(path, [])
    assert lines[0].startswith(f"{path}: ok")
    data = spec.read_yaml(path)
    if validation.is_tune(data):
        assert "dimensions" in lines[0] and "runs of" in lines[1]
    elif validation.is_sweep(data):
        assert " runs" in lines[0] and "batches" in lines[1] and "MiB" in lines[2]


def test_shipped_configs_are_the_checkout_configs():
    assert shipped.names() == sorted(p.relative_to(CONFIGS).as_posix() for p in _shipped_yaml())
    assert shipped.path("fpga.yaml").read_text() == (CONFIGS / "fpga.yaml").read_text()


def test_every_package_is_listed_for_the_wheel():
    listed = set(tomllib.loads((ROOT / "pyproject.toml").read_text())
                 ["tool"]["setuptools"]["packages"])
    found = {".".join(p.parent.relative_to(ROOT).parts)
             for top in ("pumactl", "hdl_gen") for p in (ROOT / top).rglob("__init__.py")}
    found.add("pumactl.configs")  # configs/, mapped by [tool.setuptools.package-dir]
    assert listed == found


def test_the_wheel_packages_every_shipped_config():
    data = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    globs = data["package-data"]["pumactl.configs"]
    assert {p.relative_to(CONFIGS).as_posix() for g in globs for p in CONFIGS.glob(g)} == \
        {p.relative_to(CONFIGS).as_posix() for p in CONFIGS.rglob("*.yaml")}


def test_every_imported_package_is_declared():
    meta = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    declared = {d.split(">")[0].split("[")[0].split("=")[0].strip().lower().replace("-", "_")
                for d in meta["dependencies"]}
    # import name -> distribution (pydantic_core comes with pydantic)
    aliases = {"yaml": "pyyaml", "pydantic_core": "pydantic", "serial": "pyserial"}
    std = set(sys.stdlib_module_names)
    # extras: dask (the dask executor), dev (cocotb for the cosimulation, test tools)
    optional = {"distributed", "dask", "cocotb", "cocotb_tools", "jsonschema", "hypothesis",
                "pytest"}
    for top in ("pumactl", "hdl_gen"):
        for path in (ROOT / top).rglob("*.py"):
            for name in _imports(path):
                root = name.split(".")[0]
                if root in std or root in ("pumactl", "hdl_gen") or root in optional:
                    continue
                assert aliases.get(root, root) in declared, f"{path.name} imports {root}"


def test_pumactl_schema_prints_both_schemas():
    for kind, key in (("scenario", "controller"), ("sweep", "monte_carlo")):
        out = subprocess.run([sys.executable, "-m", "pumactl", "schema", kind],
                             capture_output=True, text=True, check=True)
        assert key in json.loads(out.stdout)["properties"]


def test_no_import_circle_anywhere_type_checking_imports_included():
    """No strongly connected set of modules in pumactl or hdl_gen, counting imports made
    only for type checking (a circle through annotations is a circle)."""
    import grimp

    graph = grimp.build_graph("pumactl", "hdl_gen")
    modules = set(graph.modules)
    edges = {m: set(graph.find_modules_directly_imported_by(m)) & modules for m in modules}
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    circles: list[list[str]] = []
    counter = [0]

    def visit(root: str) -> None:  # Tarjan's algorithm, iteratively
        work = [(root, iter(sorted(edges[root])))]
        index[root] = low[root] = counter[0]
        counter[0] += 1
        stack.append(root)
        on_stack.add(root)
        while work:
            node, successors = work[-1]
            for nxt in successors:
                if nxt not in index:
                    index[nxt] = low[nxt] = counter[0]
                    counter[0] += 1
                    stack.append(nxt)
                    on_stack.add(nxt)
                    work.append((nxt, iter(sorted(edges[nxt]))))
                    break
                if nxt in on_stack:
                    low[node] = min(low[node], index[nxt])
            else:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[node])
                if low[node] == index[node]:
                    component = []
                    while True:
                        member = stack.pop()
                        on_stack.discard(member)
                        component.append(member)
                        if member == node:
                            break
                    if len(component) > 1:
                        circles.append(sorted(component))

    for module in sorted(modules):
        if module not in index:
            visit(module)
    assert circles == [], circles


def test_both_loops_unpack_their_bundles_by_name_in_the_same_lines():
    """The kernel's lane loop and the FPGA plugin's generated loop unpack the bundles
    with the statements pumactl.sim.kernel.bundles.unpacking writes (by field name, so
    a field added to a bundle cannot shift the others)."""
    import inspect

    from hdl_gen.bittrue import compiled_loop
    from pumactl.sim.kernel import bundles, loop

    kernel = inspect.getsource(loop.lane_loop)
    assert bundles.unpacking("    ") in kernel
    from hdl_gen.design.fixed import from_scenario
    from pumactl import spec as spec_
    from tests.conftest import CONFIGS

    fixed = from_scenario(spec_.load(CONFIGS / "fpga.yaml"), "fpga.yaml")
    generated, _layout = compiled_loop.loop_source(fixed)
    assert bundles.unpacking("    ", law=compiled_loop.FixedLawArrays) in generated
    for argument, bundle in bundles.LOOP_ARGUMENTS:  # every field, by its name
        for field in bundle._fields:
            assert f"{field} = {argument}.{field}" in kernel
    assert " = plant\n" not in kernel and " = law_arrays\n" not in generated


def test_the_core_knows_no_plugin_law_by_name():
    """Uninstalled, the example law is nowhere: no core module names it, and with only
    what pumactl ships registered, its type is unknown and its package is never
    imported (a fresh interpreter)."""
    for package in ("pumactl", "hdl_gen"):
        for path in (ROOT / package).rglob("*.py"):
            assert "super_twisting" not in path.read_text(), path
    code = ("import sys\nfrom pumactl import spec\nfrom pumactl.spec import registry\n"
            "with registry.shipped_only():\n"
            "    kinds = list(registry.controller_types())\n"
            "    try:\n"
            "        spec.from_dict({'controller': {'type': 'super_twisting'}}, 'x.yaml')\n"
            "    except spec.ConfigError as err:\n"
            "        print(err)\n"
            "print(kinds)\n"
            "print('pumactl_super_twisting' in sys.modules)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, timeout=120).stdout.splitlines()
    assert out[0].startswith("x.yaml: controller.type: must be one of 'boundary_layer'")
    assert out[0].endswith("'fuzzy_smc', got 'super_twisting'"), out[0]
    assert out[1] == str(["boundary_layer", "smc", "pd_gravity", "computed_torque",
                          "fuzzy_smc"])
    assert out[2] == "False"
