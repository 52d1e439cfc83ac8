"""A box over an arm's link parameters, for Monte Carlo and ``tune``: each draw a
physical arm, or refused.

``plant.uncertainty`` with ``mode: uniform`` and ``fraction: f`` draws, per link,
independently and uniformly in ``[1 - f, 1 + f]``, a factor on

- the mass,
- each coordinate of the centre of mass (in the link frame),
- the spread of the mass along each principal axis of its inertia (the second moment
  ``S_k = tr(I) / 2 - I_k``, the axes kept), on top of the mass's factor.

The principal moments are ``I_k = S_x + S_y + S_z - S_k``: a body's spreads are never
negative, and scaling them by positive factors keeps them so, which is the triangle
inequality. So a draw from a physical link is physical by construction (drawing the
moments themselves is not: a thin rod's two large moments drift apart and break it);

and per joint a factor on the armature, the viscous friction and both Coulomb levels.
a lumped arm's (``consistency: lumped``: identified moments whose spreads may be
negative) has its principal moments scaled instead, which keeps them positive. Every
draw is still checked, and one whose link is no body its file accepts is refused with
one line naming the run's seed, the link and the problem: it is never simulated.
``mode: scale`` multiplies every mass, inertia and armature by ``scale`` (a heavier or
lighter arm of the same shape).
"""

from __future__ import annotations

import numpy as np

from pumactl.plant.chain import Chain, Joint, JointFriction
from pumactl.plant.spatial import Inertial
from pumactl.plant.urdf import inertia_problem
from pumactl.spec.errors import PumactlError

MAX_FRACTION = 1.0  # a factor 1 - f must stay positive: a mass never reaches zero


class DrawError(PumactlError):
    """A draw of the box that is no rigid body (or a mode an arm does not take)."""


def perturbed(chain: Chain, factors: dict[str, np.ndarray], consistency: str,
              where: str) -> Chain:
    """``chain`` with its parameters multiplied by ``factors`` (arrays (n,), (n, 3)
    as :func:`uniform_factors` draws them); refused when a link is not physical."""
    joints = []
    for i, j in enumerate(chain.joints):
        b = j.body
        moments, axes = np.linalg.eigh(b.inertia)
        mass = b.mass * factors["mass"][i]
        if consistency == "strict":  # the mass's second moment along each axis, scaled
            spread = 0.5 * moments.sum() - moments
            spread = spread * factors["mass"][i] * factors["inertia"][i]
            moments = spread.sum() - spread
        else:  # lumped moments (their spreads may be negative): scaled as they are
            moments = moments * factors["mass"][i] * factors["inertia"][i]
        tensor = axes @ np.diag(moments) @ axes.T
        problem = inertia_problem(mass, 0.5 * (tensor + tensor.T), consistency)
        if problem:
            raise DrawError(f"{where} makes link {i + 1} ({j.name}) no rigid "
                               f"body: {problem}; a smaller fraction keeps every draw "
                               "physical")
        joints.append(Joint(j.name, j.kind, j.origin_rotation, j.origin_translation, j.axis,
                            Inertial(mass, b.com * factors["com"][i], tensor), j.limits))
    f = chain.friction
    friction = JointFriction(f.armature * factors["armature"], f.viscous * factors["viscous"],
                             f.coulomb_forward * factors["coulomb"],
                             f.coulomb_backward * factors["coulomb"])
    return Chain(joints, friction, chain.coulomb_velocity, name=chain.name,
                 consistency=chain.consistency)


def uniform_factors(n: int, fraction: float, rng: np.random.Generator) -> dict[str, np.ndarray]:
    """Factors in [1 - fraction, 1 + fraction], drawn in a fixed order (a run's draw
    depends on its seed only)."""
    def box(*shape):
        return 1.0 + fraction * rng.uniform(-1.0, 1.0, shape)

    return {"mass": box(n), "com": box(n, 3), "inertia": box(n, 3), "armature": box(n),
            "viscous": box(n), "coulomb": box(n)}


def scale_factors(n: int, scale: float) -> dict[str, np.ndarray]:
    """Every mass, inertia and armature times ``scale``; the geometry and friction kept."""
    one = np.ones(n)
    return {"mass": one * scale, "com": np.ones((n, 3)), "inertia": np.full((n, 3), scale),
            "armature": one * scale, "viscous": one, "coulomb": one}


def draw(chain: Chain, unc, generator, where: str, plant: Chain | None = None) -> Chain:
    """The arm an :class:`~pumactl.spec.Uncertainty` spec describes, its random factors
    from ``generator()`` (a run's own stream; called only when the mode draws);
    ``plant`` is what ``mode: plant`` copies (the controller's model of the true arm).

    Raises
    ------
    PumactlError
        A mode an arm does not take, a fraction of 1 or more, or an unphysical draw.
    """
    if unc.mode == "nominal":
        return chain
    if unc.mode == "plant":
        if plant is None:
            raise ValueError("mode 'plant' needs the plant's arm")
        return plant
    if unc.overrides:
        raise DrawError(f"{where}: overrides name the AKB constants; an arm's parameters "
                           "are its file's")
    if unc.mode == "scale":
        return perturbed(chain, scale_factors(chain.n, unc.scale), chain.consistency, where)
    if unc.mode == "uniform":
        if not 0.0 <= unc.fraction < MAX_FRACTION:
            raise DrawError(f"{where}: fraction {unc.fraction:g}: an arm's box is a relative "
                               f"half-width, below {MAX_FRACTION:g} (a factor 1 - f on a mass "
                               "stays positive)")
        return perturbed(chain, uniform_factors(chain.n, unc.fraction, generator()),
                         chain.consistency, where)
    raise DrawError(f"{where}: mode {unc.mode!r} names the AKB constants' corners; an arm "
                       "takes nominal, uniform, scale or plant")
