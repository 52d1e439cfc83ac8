"""Target devices as data: each FPGA's budgets, with where every figure comes from.

``hdl.device`` names an entry of :data:`DEVICES`; the report checks the
synthesised design against its budgets ("fits: yes/no" per resource) and the
latency against the control period. Another device is another entry here,
not code.

Sources. The XA3S1600E totals are the ones the paper's own ISE utilisation
summary prints (610 of 29504 LUTs, 77 of 3688 CLBs, 305 of 14752 slices, 27 of
36 multipliers, 648 K block RAM; ``../shared/paper/README.md``). They agree
with Xilinx DS312, Module 1, Table 1 ("Summary of Spartan-3E FPGA
Attributes") for the XC3S1600E, of which the XA part is the automotive grade
(DS635, Table 1); the stored public copies of DS312 searched for this project
hold only that table's heading, so the DS312 figures are marked unconfirmed
here. The XC3S500E entry is DS312 Module 1, Table 1, from the same table,
equally unconfirmed in the stored copies.
"""

from __future__ import annotations

from dataclasses import dataclass

BRAM_BITS_PER_BLOCK = 18 * 1024  # RAMB16: 16 Kbit data + 2 Kbit parity


@dataclass(frozen=True)
class Device:
    """One FPGA's budgets. ``sources`` says where each figure comes from."""

    name: str
    family: str
    luts: int
    flip_flops: int
    slices: int
    mult18x18: int
    bram_blocks: int
    speed_grade: str
    sources: dict

    @property
    def bram_bits(self) -> int:
        return self.bram_blocks * BRAM_BITS_PER_BLOCK

    def budgets(self) -> dict[str, int]:
        """Resource -> capacity, keyed like :func:`hdl_gen.toolchain.synth.summarize`."""
        return {"LUTs": self.luts, "flip-flops": self.flip_flops,
                "MULT18X18": self.mult18x18, "BRAM": self.bram_blocks}

    def fits(self, summary: dict) -> dict[str, dict]:
        """Per resource: used, capacity, fraction and whether it fits."""
        out = {}
        for key, capacity in self.budgets().items():
            used = int(summary.get(key, 0))
            out[key] = {"used": used, "capacity": capacity, "fraction": used / capacity,
                        "fits": used <= capacity}
        # two LUTs and two flip-flops per slice: a lower bound on the slices used
        slices = max((int(summary.get("LUTs", 0)) + 1) // 2,
                     (int(summary.get("flip-flops", 0)) + 1) // 2)
        out["slices (lower bound)"] = {"used": slices, "capacity": self.slices,
                                       "fraction": slices / self.slices,
                                       "fits": slices <= self.slices}
        return out

    def describe(self) -> dict:
        return {"name": self.name, "family": self.family, "speed_grade": self.speed_grade,
                **self.budgets(), "slices": self.slices, "bram_bits": self.bram_bits,
                "sources": dict(self.sources)}


_DS312_T1 = ("Xilinx DS312, Module 1, Table 1 (Summary of Spartan-3E FPGA Attributes); "
             "not confirmed in the stored public copies")
DEVICES = {
    "xa3s1600e": Device(
        name="XA3S1600E", family="Spartan-3E", luts=29504, flip_flops=29504, slices=14752,
        mult18x18=36, bram_blocks=36, speed_grade="-4",
        sources={"LUTs, slices, MULT18X18, block RAM": "the paper's ISE utilisation summary "
                 "(29504 LUTs, 14752 slices, 36 multipliers, 648 K block RAM = 36 x 18 Kbit); "
                 "also " + _DS312_T1,
                 "flip-flops": "two per slice (DS312 Module 2, CLB overview; " + _DS312_T1
                 + ")",
                 "speed grade": "-4, the slower of the family's two (DS312 Module 3, p. 124, "
                 "Switching Characteristics: 'All Spartan-3E FPGAs ship in two speed grades: "
                 "-4 and the higher performance -5'); the paper does not say which"}),
    "xc3s500e": Device(
        name="XC3S500E", family="Spartan-3E", luts=9312, flip_flops=9312, slices=4656,
        mult18x18=20, bram_blocks=20, speed_grade="-4",
        sources={"all": _DS312_T1}),
}


def get(name: str) -> Device:
    try:
        return DEVICES[name]
    except KeyError:
        raise KeyError(f"unknown device {name!r}; known: {', '.join(sorted(DEVICES))}") \
            from None
