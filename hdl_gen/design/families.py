"""Primitives beyond the core that the op graph's readers learn from their family.

A node kind a family adds (``"sqrt"``, :mod:`hdl_gen.design.sqrt`) is registered here
once, with everything the readers of :class:`hdl_gen.design.graph.GraphOps` need: its
latency on the serial schedule, its lines in the generated numba model, its interval
for the range proof and its hardware on the serial datapath. The core kinds (``mul``,
``add``, ...) and the fuzzy rule family's stay written out in those readers.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass


@dataclass(frozen=True)
class Primitive:
    """One node kind of a family.

    Attributes
    ----------
    kind : str
    latency : callable
        ``latency(node)`` -> cycles from its issue to its result on the serial schedule.
    emit : callable
        ``emit(var, arg_names, node)`` -> the generated model's lines that set ``var``.
    bound : callable
        ``bound(node, arg_intervals)`` -> the (lo, hi) interval of its result.
    serial : callable
        ``serial(builder, node, arg_signals, cycle)``: its hardware on the serial datapath,
        its result register enabled in ``cycle``.
    """

    kind: str
    latency: Callable
    emit: Callable
    bound: Callable
    serial: Callable


PRIMITIVES: dict[str, Primitive] = {}


def primitive(p: Primitive) -> None:
    """Register a family's node kind (again: the same record replaces itself)."""
    PRIMITIVES[p.kind] = p
