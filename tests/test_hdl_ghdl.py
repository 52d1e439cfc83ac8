"""The emitted VHDL in GHDL: the export's testbench, a broken design, the closed loop."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from hdl_gen.checks import ghdl
from hdl_gen.checks.vectors import expected, make_inputs, read_vector_file, write_vector_file
from hdl_gen.flow.export import export
from hdl_gen.rtl.convert import ENTITY, Design, convert
from pumactl.spec import load
from tests.conftest import CONFIGS, require_ghdl

FPGA = CONFIGS / "fpga.yaml"
# GHDL on the vectors (the cocotb closed loop through the board top: test_board.py)
pytestmark = [pytest.mark.ghdl, pytest.mark.slow]


# GHDL runs a vector of the default design (67 cycles) in about 25 ms here: 10,000 took
# over 4 min of CI; `pumactl export-vhdl --vectors 10000` runs them all.
VECTORS = 1_500


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    require_ghdl()
    folder = tmp_path_factory.mktemp("export") / "fpga"
    manifest = export(load(FPGA), folder, n_vectors=VECTORS, seed=11,
                      progress=lambda _t: None)
    return folder, manifest


def test_the_vhdl_is_bit_exact_with_the_model_on_1500_vectors(exported):
    folder, manifest = exported
    g = manifest["checks"]["ghdl"]
    assert g["ran"] and g["vectors"] == VECTORS and g["mismatches"] == 0
    # measured on every vector, and equal to the schedule's figures
    lat = manifest["latency_cycles"]
    assert g["latency"] == [lat, lat] and g["timing_errors"] == 0
    assert g["initiation_interval"] == [lat + 1, lat + 1] == [manifest[
        "initiation_interval_cycles"]] * 2
    names = {p.name for p in folder.iterdir()}
    assert {f"{ENTITY}.vhd", "pck_myhdl_011.vhd", f"{ENTITY}.v", f"tb_{ENTITY}.vhd",
            "vectors.txt", "manifest.json", "README.md", "operators.md"} <= names
    assert json.loads((folder / "manifest.json").read_text())["config_hash"]


def _check(folder, design, inputs, tau):
    folder.mkdir(parents=True)
    report = convert(design, folder, "VHDL")
    write_vector_file(folder / "vectors.txt", inputs, tau)
    (folder / f"tb_{ENTITY}.vhd").write_text(ghdl.testbench_vhdl(
        design.spec, ENTITY, latency=report["latency_cycles"],
        interval=report["initiation_interval_cycles"]))
    return ghdl.run_testbench(folder, ENTITY, ["pck_myhdl_011.vhd", f"{ENTITY}.vhd"],
                              f"tb_{ENTITY}.vhd")


def test_a_broken_gain_or_width_fails_the_check(tmp_path):
    """On the SMC-only datapath (quick to convert): the check that passes with the right
    design fails when one gain or one format is off."""
    require_ghdl()
    design = Design.from_scenario(load(FPGA, ["controller.estimators=[]"]))
    inputs = make_inputs(design.spec, 300, seed=4)
    tau = expected(design.spec, inputs)["tau"]
    good = _check(tmp_path / "good", design, inputs, tau)
    assert good.passed
    # K_D of joint 2 one LSB off: the hardware's reset value differs from the model's
    gains = {**design.spec.gains, "KD": design.spec.gains["KD"] + np.array([0, 1, 0])}
    broken = dataclasses.replace(design, spec=dataclasses.replace(design.spec, gains=gains))
    bad = _check(tmp_path / "gain", broken, inputs, tau)
    assert bad.ran and bad.mismatches > 0 and not bad.passed
    # the product K_D s one fraction bit coarser
    f = design.spec.formats
    narrower = {**f, "tau": dataclasses.replace(f["tau"], frac=f["tau"].frac - 1)}
    broken = dataclasses.replace(design, spec=dataclasses.replace(design.spec, formats=narrower))
    bad = _check(tmp_path / "width", broken, inputs, tau)
    assert bad.ran and bad.mismatches > 0


def test_export_without_ghdl_still_writes_the_folder(tmp_path, monkeypatch):
    from hdl_gen.toolchain import tools

    # a PUMACTL_GHDL override that names no command: the reason names the override
    monkeypatch.setenv("PUMACTL_GHDL", "/nonexistent/ghdl")
    tools.find.cache_clear()
    try:
        manifest = export(load(FPGA, ["controller.estimators=[]"]), tmp_path / "x",
                          n_vectors=20, progress=lambda _t: None)
    finally:
        tools.find.cache_clear()
    assert manifest["checks"]["ghdl"] == {
        "ran": False, "reason": "PUMACTL_GHDL='/nonexistent/ghdl' is not a command"}
    assert (tmp_path / "x" / f"{ENTITY}.vhd").exists()
    spec = Design.from_scenario(load(FPGA, ["controller.estimators=[]"])).spec
    inputs, tau = read_vector_file(tmp_path / "x" / "vectors.txt")
    assert np.array_equal(tau, expected(spec, inputs)["tau"])
    assert make_inputs(spec, 20)["q"].shape == (20, 3)
