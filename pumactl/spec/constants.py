"""The published PUMA 560 constants, by name, with their tolerances: data, not model.

Source: Tables 1 and 2 of Piltan et al. (IJRA 2(5), 2011), which reproduce
Armstrong, Khatib and Burdick (ICRA 1986), as transcribed and checked in
``shared/reference/puma560-akb.md``. Inertial constants are in kg m^2,
gravitational constants in N m.

They live in the spec layer because scenarios name them (``plant.uncertainty.
overrides``, ``corner``) and are validated against these names at load; the
plant (:mod:`pumactl.plant.params`) builds its parameter arrays from this table.
"""

from __future__ import annotations

import functools

# name: (nominal, published +/- tolerance)
AKB_CONSTANTS: dict[str, tuple[float, float]] = {
    # Table 1, inertial constants (kg m^2). The paper's table prints I8 as "I_g".
    "I1": (1.43, 0.05),
    "I2": (1.75, 0.07),
    "I3": (1.38, 0.05),
    "I4": (0.69, 0.02),
    "I5": (0.372, 0.031),
    "I6": (0.333, 0.016),
    "I7": (0.298, 0.029),
    "I8": (-0.134, 0.014),
    "I9": (0.0238, 0.012),
    "I10": (-0.0213, 0.0022),
    "I11": (-0.0142, 0.0070),
    "I12": (-0.011, 0.0011),
    "I13": (-0.00379, 0.0009),
    "I14": (0.00164, 0.00007),
    "I15": (0.00125, 0.0003),
    "I16": (0.00124, 0.0003),
    "I17": (0.000642, 0.0003),
    "I18": (0.000431, 0.00013),
    "I19": (0.0003, 0.0014),
    "I20": (-0.000202, 0.0008),
    "I21": (-0.0001, 0.0006),
    "I22": (-0.000058, 0.00001),
    "I23": (0.00004, 0.00002),
    # Motor (rotor) inertias reflected to the joints (kg m^2).
    "Im1": (1.14, 0.27),
    "Im2": (4.71, 0.54),
    "Im3": (0.827, 0.093),
    "Im4": (0.2, 0.016),
    "Im5": (0.179, 0.014),
    "Im6": (0.193, 0.016),
    # Table 2, gravitational constants (N m).
    "g1": (-37.2, 0.5),
    "g2": (-8.44, 0.20),
    "g3": (1.02, 0.50),
    "g4": (0.249, 0.025),
    "g5": (-0.0282, 0.0056),
}


PARAMETER_NAMES: tuple[str, ...] = tuple(AKB_CONSTANTS)


@functools.cache  # a property of the table: computed once (a check runs it per sample)
def max_box_fraction() -> tuple[float, str]:
    """The largest fraction of the published tolerance box that keeps the sign of every
    constant the published box keeps signed, and the constant that sets it.

    The published box already lets three tiny couplings (I19, I20, I21) change sign;
    past this fraction (1.98, I9) it starts flipping the others, up to the inertias.
    """
    ratios = [(abs(nominal) / tol, name) for name, (nominal, tol) in AKB_CONSTANTS.items()
              if tol > 0 and abs(nominal) > tol]
    return min(ratios)
