"""Place and route on a real device (hdl_gen/toolchain/route.py): nextpnr's own report read
per seed, min / median / max over the seeds, and a run that anyone can repeat from the
command the report names."""

from __future__ import annotations

import json
import shlex
import subprocess

import pytest

from hdl_gen.catalog import targets
from hdl_gen.toolchain import route, tools
from pumactl.spec import load
from tests.conftest import CONFIGS

TARGET = targets.TARGETS["lfe5u-85f"]


def nextpnr_report(fmax: float) -> dict:
    return {"fmax": {"$glbnet$clk$TRELLIS_IO_IN": {"achieved": fmax, "constraint": 50}},
            "utilization": {"TRELLIS_COMB": {"available": 83640, "used": 550},
                            "TRELLIS_FF": {"available": 83640, "used": 387},
                            "MULT18X18D": {"available": 156, "used": 4},
                            "TRELLIS_IO": {"available": 365, "used": 353}},
            "critical_paths": []}


def test_a_seed_reads_fmax_slack_and_resources_from_the_nextpnr_report():
    seed = route.read_report(nextpnr_report(62.5), TARGET, 50.0)
    assert seed["fmax_mhz"] == 62.5 and seed["met"]
    assert seed["slack_ns"] == pytest.approx(20.0 - 16.0)
    assert seed["resources"]["LUTs"] == {"used": 550, "available": 83640}
    assert seed["resources"]["block RAM (DP16KD)"] == {"used": 0, "available": 0}
    missed = route.read_report(nextpnr_report(40.0), TARGET, 50.0)
    assert not missed["met"] and missed["slack_ns"] == pytest.approx(20.0 - 25.0)
    with pytest.raises(ValueError, match="names no clock"):
        route.read_report({"utilization": {}}, TARGET, 50.0)


def test_the_seeds_give_min_median_max_and_the_line_says_what_was_missed():
    runs = [{"seed": i + 1, **route.read_report(nextpnr_report(f), TARGET, 50.0),
             "command": "x"} for i, f in enumerate([52.0, 48.0, 55.0])]
    r = route.summarize(runs, TARGET, 50.0, "yosys")
    assert r["fmax_mhz"] == {"min": 48.0, "median": 52.0, "max": 55.0}
    assert r["met"] == 2 and not r["all_met"]
    line = route.line(r)
    assert line.startswith("routed on the LFE5U-85F-6BG756C at 50 MHz: MISSED on 1 of 3 seeds")
    assert "Fmax 48.0 / 52.0 / 55.0 MHz" in line


@pytest.mark.slow  # Yosys for ECP5, two nextpnr runs (the report's, ours), SMC-only
@pytest.mark.yosys
def test_a_routed_seed_is_reproduced_by_the_command_the_report_names(tmp_path):
    from hdl_gen.flow.export import export

    if not (tools.find("yosys").found and tools.find("nextpnr-ecp5").found):
        pytest.fail("Yosys and nextpnr-ecp5 are pumactl dependencies")
    folder = tmp_path / "smc"
    sc = load(CONFIGS / "fpga.yaml", ["controller.estimators=[]", "hdl.architecture=shared",
                                       "hdl.gains=constant"])
    export(sc, folder, n_vectors=5, check=False, progress=lambda _t: None)
    r = route.route(folder, "pumactl_controller", TARGET, 40.0, 1, progress=lambda _t: None)
    assert r["ran"], r.get("reason")
    assert [s["seed"] for s in r["seeds"]] == [1]
    assert r["resources"]["multipliers (MULT18X18D)"]["used"]["median"] == 4
    # our own nextpnr run, from the report's command line, in another folder
    again = tmp_path / "again"
    again.mkdir()
    (again / "route-lfe5u-85f.json").write_text((folder / "route-lfe5u-85f.json").read_text())
    cmd = shlex.split(r["seeds"][0]["command"])
    cmd[0] = tools.find("nextpnr-ecp5").command[0]
    cmd[cmd.index("--report") + 1] = "mine.json"
    subprocess.run([*cmd, "--quiet"], cwd=again, check=True, timeout=1800,
                   capture_output=True)
    mine = route.read_report(json.loads((again / "mine.json").read_text()), TARGET, 40.0)
    assert mine["fmax_mhz"] == pytest.approx(r["seeds"][0]["fmax_mhz"], rel=0.01)
