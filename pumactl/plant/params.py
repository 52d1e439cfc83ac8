"""PUMA 560 inertial and gravitational constants, with their published tolerances.

Source: Tables 1 and 2 of Piltan et al. (IJRA 2(5), 2011), which reproduce
Armstrong, Khatib and Burdick (ICRA 1986), as transcribed and checked in
``shared/reference/puma560-akb.md``. Inertial constants are in kg m^2,
gravitational constants in N m.

A parameter set is an array over :data:`PARAMETER_NAMES`, of shape ``(P,)`` for
one plant or ``(N, P)`` for a batch of plants (one per simulated scenario).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from pumactl.spec.constants import AKB_CONSTANTS as _TABLE
from pumactl.spec.constants import PARAMETER_NAMES

NOMINAL: np.ndarray = np.array([v[0] for v in _TABLE.values()])
TOLERANCE: np.ndarray = np.array([v[1] for v in _TABLE.values()])
NOMINAL.setflags(write=False)
TOLERANCE.setflags(write=False)
_INDEX = {name: i for i, name in enumerate(PARAMETER_NAMES)}

# Constants that enter the joint 1-3 model with the wrist locked. I14, I17, I19,
# I20 and I23 only couple the wrist; I21 is left out as the reference advises;
# Im4..Im6 belong to the wrist motors.
USED_BY_ARM: frozenset[str] = frozenset(
    ["I1", "I2", "I3", "I4", "I5", "I6", "I7", "I8", "I9", "I10", "I11", "I12", "I13",
     "I15", "I16", "I18", "I22", "Im1", "Im2", "Im3", "g1", "g2", "g3", "g4", "g5"]
)


def index_of(name: str) -> int:
    """Position of parameter ``name`` in :data:`PARAMETER_NAMES`.

    Raises
    ------
    KeyError
        With the list of valid names, if ``name`` is not a PUMA 560 constant.
    """
    try:
        return _INDEX[name]
    except KeyError:
        raise KeyError(
            f"unknown PUMA 560 parameter {name!r}; expected one of {', '.join(PARAMETER_NAMES)}"
        ) from None


@dataclass(frozen=True, eq=False)
class Puma560Params:
    """A frozen set of PUMA 560 constants, for one plant or a batch of plants.

    Parameters
    ----------
    values : ndarray, shape (P,) or (N, P)
        Values in the order of :data:`PARAMETER_NAMES` (kg m^2 and N m).
    """

    values: np.ndarray

    def __post_init__(self) -> None:
        v = np.array(self.values, dtype=float)
        if v.ndim not in (1, 2) or v.shape[-1] != len(PARAMETER_NAMES):
            raise ValueError(
                f"parameter values must have shape (P,) or (N, P) with P = "
                f"{len(PARAMETER_NAMES)}, got {v.shape}"
            )
        if not np.all(np.isfinite(v)):
            raise ValueError("parameter values must be finite")
        v.setflags(write=False)
        object.__setattr__(self, "values", v)

    @classmethod
    def nominal(cls, **overrides: float) -> Puma560Params:
        """The published nominal constants, with optional named overrides."""
        values = NOMINAL.copy()
        for name, value in overrides.items():
            values[index_of(name)] = value
        return cls(values)

    @property
    def batch_size(self) -> int | None:
        """N for a batch of plants, ``None`` for a single plant."""
        return self.values.shape[0] if self.values.ndim == 2 else None

    def __getitem__(self, name: str) -> float | np.ndarray:
        """One constant: a float, or an array of shape (N,) for a batch."""
        return self.values[..., index_of(name)]

    def as_dict(self) -> dict[str, float] | list[dict[str, float]]:
        """Plain mapping (or list of mappings for a batch), for run records."""
        if self.values.ndim == 1:
            return {n: float(x) for n, x in zip(PARAMETER_NAMES, self.values, strict=True)}
        return [
            {n: float(x) for n, x in zip(PARAMETER_NAMES, row, strict=True)}
            for row in self.values
        ]

    def with_overrides(self, overrides: Mapping[str, float]) -> Puma560Params:
        """A copy with some constants replaced by exact values."""
        values = self.values.copy()
        for name, value in overrides.items():
            values[..., index_of(name)] = value
        return Puma560Params(values)


def uniform_in_box(
    rng: np.random.Generator, n: int | None = None, *, fraction: float = 1.0
) -> Puma560Params:
    """Draw constants uniformly in the published box ``nominal +/- fraction * tolerance``.

    Parameters
    ----------
    rng : numpy.random.Generator
        Source of randomness; no global state is used.
    n : int or None
        Batch size. ``None`` draws a single plant, shape (P,).
    fraction : float
        Scale of the box, 1.0 for the published tolerances.
    """
    shape = (len(PARAMETER_NAMES),) if n is None else (n, len(PARAMETER_NAMES))
    u = rng.uniform(-1.0, 1.0, size=shape)
    return Puma560Params(NOMINAL + fraction * u * TOLERANCE)


def corner(signs: str | Mapping[str, float], *, fraction: float = 1.0) -> Puma560Params:
    """A fixed corner of the tolerance box.

    Parameters
    ----------
    signs : {"upper", "lower"} or mapping of name to -1, 0 or +1
        ``"upper"`` puts every constant at ``nominal + tolerance``, ``"lower"`` at
        ``nominal - tolerance``; a mapping moves only the named constants.
    fraction : float
        Scale of the box, 1.0 for the published tolerances.
    """
    if signs == "upper":
        s = np.ones(len(PARAMETER_NAMES))
    elif signs == "lower":
        s = -np.ones(len(PARAMETER_NAMES))
    elif isinstance(signs, Mapping):
        s = np.zeros(len(PARAMETER_NAMES))
        for name, sign in signs.items():
            s[index_of(name)] = sign
    else:
        raise ValueError(f"corner must be 'upper', 'lower' or a mapping, got {signs!r}")
    return Puma560Params(NOMINAL + fraction * s * TOLERANCE)


def scaled(factor: float) -> Puma560Params:
    """Every constant multiplied by ``factor`` (1.1: a plant 10 % heavier everywhere)."""
    return Puma560Params(NOMINAL * factor)
