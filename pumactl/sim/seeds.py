"""Independent random streams derived from one scenario seed.

Each consumer of randomness gets its own stream, keyed by a fixed stream id, so
adding a random draw in one place never shifts the numbers drawn in another.
There is no global seeding anywhere in pumactl.
"""

from __future__ import annotations

import numpy as np

STREAM_PLANT = 1
STREAM_MODEL = 2
STREAM_NOISE = 3


def rng(seed: int, stream: int) -> np.random.Generator:
    """The generator of ``stream`` under root ``seed``."""
    return np.random.default_rng([seed, stream])
