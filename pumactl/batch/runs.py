"""A sweep's runs: :class:`Run`, the :class:`GroupSource` a Monte Carlo sample is built
from, and :class:`Runs`, the compact sequence a plan keeps them in.

A run is keyed by its id (the hash of its fully resolved scenario). A group's later
Monte Carlo samples are kept by id alone and built again, exactly, where they are
needed (in a worker, for its chunk), so a plan's memory does not grow with its samples.
"""

from __future__ import annotations

import bisect
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from pumactl.batch.template import SampleTemplate
from pumactl.spec import MonteCarloSpec, Scenario
from pumactl.spec.schema import batch_key


class GroupSource:
    """What the later Monte Carlo samples of one group are built from, exactly as the
    expansion built them: the group's resolved data, its first sample, that sample's
    draws and the spec's Monte Carlo axes (:class:`~pumactl.batch.template.SampleTemplate`).

    A plan keeps this once per group instead of a scenario per sample (a scenario is
    about 1.2 KB, a run of a 100,000-run sweep then about 0.2 KB), and a chunk sends it
    to its worker once, where the samples are built again. Picklable; the template is
    made once per process that uses it.
    """

    def __init__(self, data: dict, first: Scenario, first_draws: dict[str, Any],
                 mc: MonteCarloSpec, where: str,
                 template: SampleTemplate | None = None) -> None:
        self.data, self.first, self.first_draws, self.mc, self.where = (
            data, first, first_draws, mc, where)
        self._template = template

    def __getstate__(self) -> dict:
        return {k: v for k, v in self.__dict__.items() if k != "_template"}

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state, _template=None)

    def scenario(self, sample: int, source: str = "monte_carlo") -> Scenario:
        """Sample ``sample``'s scenario (its draws from :func:`monte_carlo_draws`)."""
        if self._template is None:
            self._template = SampleTemplate(self.data, self.first, self.first_draws,
                                            self.where)
        return self._template.make(monte_carlo_draws(self.mc, sample), source)


@dataclass(frozen=True, slots=True)
class Run:
    """One run of a sweep: its index, swept values, resolved scenario and key.

    A later Monte Carlo sample keeps no scenario of its own (``stored`` is None): its
    :attr:`scenario` is built again from its group's :class:`GroupSource` when asked
    for, the same object the expansion validated and hashed.
    """

    index: int
    group: int                 # grid point (and zip row); Monte Carlo samples share it
    sample: int                # Monte Carlo sample within the group
    values: dict[str, Any]     # the swept values, by key
    stored: Scenario | None    # the scenario, or None: built from ``source``
    run_id: str = field(default="")
    source: GroupSource | None = None
    key: tuple | None = None   # its batch key (pumactl.spec.schema.batch_key)

    @property
    def scenario(self) -> Scenario:
        """The run's fully resolved scenario."""
        if self.stored is not None:
            return self.stored
        return self.source.scenario(self.sample)

    @property
    def like(self) -> Scenario:
        """A scenario of this run's shape: its own, or its group's first sample (the
        draws change neither its horizon, its rates nor its engine)."""
        return self.stored if self.stored is not None else self.source.first

    @property
    def batch_key(self) -> tuple:
        return self.key if self.key is not None else batch_key(self.scenario)

    def payload(self) -> Scenario | tuple[GroupSource, int]:
        """What a worker needs to build the scenario (:func:`resolve`): the scenario,
        or its group's source and the sample."""
        return self.stored if self.stored is not None else (self.source, self.sample)


class Runs(Sequence):
    """A plan's runs, in index order, as compact as a run can be kept.

    A group of Monte Carlo samples built from a :class:`GroupSource` keeps its first run,
    then per later sample only its 16-character id (in an array, 16 bytes) and, should a
    draw have changed it, its batch key; each :class:`Run` is made when it is read. Other
    runs are kept as they are. So a 100,000-run sweep's plan holds about 2 MB of runs,
    not 170.
    """

    def __init__(self) -> None:
        self._blocks: list = []   # Run, or _Samples: in index order
        self._starts: list[int] = []
        self._count = 0

    def append(self, run: Run) -> None:
        """Add the run of index ``len(self)``."""
        last = self._blocks[-1] if self._blocks else None
        if _Samples.takes(last, run):
            last.add(run)
        elif (isinstance(last, Run) and run.source is not None
              and last.stored is run.source.first and _Samples.takes(None, run)):
            self._blocks[-1] = _Samples(last, run)
        else:
            self._blocks.append(run)
            self._starts.append(run.index)
        self._count += 1

    def __len__(self) -> int:
        return self._count

    def __getitem__(self, i):
        if isinstance(i, slice):
            return tuple(self[k] for k in range(*i.indices(self._count)))
        if i < 0:
            i += self._count
        if not 0 <= i < self._count:
            raise IndexError("run index out of range")
        block = self._blocks[bisect.bisect_right(self._starts, i) - 1]
        return block if isinstance(block, Run) else block.run(i)

    def __iter__(self) -> Iterator[Run]:
        for block in self._blocks:
            if isinstance(block, Run):
                yield block
            else:
                yield from block.runs()


class Subset(Sequence):
    """The runs of ``runs`` at ``positions`` (ascending), each made when it is read: the
    runs a sweep has still to do, without a list of them."""

    def __init__(self, runs: Sequence[Run], positions) -> None:
        self.runs, self.positions = runs, np.asarray(positions, dtype=np.int64)

    def __len__(self) -> int:
        return len(self.positions)

    def __getitem__(self, i):
        if isinstance(i, slice):
            return Subset(self.runs, self.positions[i])
        return self.runs[int(self.positions[i])]

    def __iter__(self) -> Iterator[Run]:
        if isinstance(self.runs, Runs) and len(self.positions) == len(self.runs):
            yield from self.runs   # all of them, in order: the fast walk
            return
        for k in self.positions.tolist():
            yield self.runs[k]


class _Samples:
    """A group's first run and its later samples' ids (and any batch key of their own)."""

    def __init__(self, first: Run, second: Run) -> None:
        self.first, self.source, self.key = first, second.source, second.key
        self.ids = bytearray()
        self.keys: dict[int, tuple] = {}   # sample -> its key, where not ``self.key``
        self.count = 1
        self.add(second)

    def __len__(self) -> int:
        return self.count

    @staticmethod
    def takes(block, run: Run) -> bool:
        """Whether ``run`` can be kept as the next sample of ``block`` (None: of a new one)."""
        if run.source is None or len(run.run_id) != _ID_BYTES or not run.run_id.isascii():
            return False
        return block is None or (isinstance(block, _Samples) and block.source is run.source
                                 and block.first.index + block.count == run.index)

    def add(self, run: Run) -> None:
        if run.key != self.key:
            self.keys[run.sample] = run.key
        self.ids += run.run_id.encode()
        self.count += 1

    def run(self, index: int) -> Run:
        sample = index - self.first.index
        if sample == 0:
            return self.first
        at = (sample - 1) * _ID_BYTES
        return _run(index, self.first.group, sample, self.first.values, None,
                    self.ids[at:at + _ID_BYTES].decode(), self.source,
                    self.keys.get(sample, self.key))

    def runs(self) -> Iterator[Run]:
        for sample in range(self.count):
            yield self.run(self.first.index + sample)


_ID_BYTES = 16  # a run id: config_hash's 16 hexadecimal characters


def _slot_setter(name: str):
    return Run.__dict__[name].__set__


_SET = tuple(_slot_setter(f) for f in ("index", "group", "sample", "values", "stored",
                                       "run_id", "source", "key"))


def _run(index, group, sample, values, stored, run_id, source, key) -> Run:
    """``Run(...)`` of values already checked, through its slots: the frozen class's
    ``__init__`` goes through ``object.__setattr__`` per field, five times slower, and a
    sweep's parent makes a run every time it reads one from a compact group."""
    run = object.__new__(Run)
    s_index, s_group, s_sample, s_values, s_stored, s_id, s_source, s_key = _SET
    s_index(run, index)
    s_group(run, group)
    s_sample(run, sample)
    s_values(run, values)
    s_stored(run, stored)
    s_id(run, run_id)
    s_source(run, source)
    s_key(run, key)
    return run


def resolve(payload: Scenario | tuple[GroupSource, int]) -> Scenario:
    """The scenario of a :meth:`Run.payload`."""
    if isinstance(payload, tuple):
        source, sample = payload
        return source.scenario(sample)
    return payload


def monte_carlo_draws(mc: MonteCarloSpec, sample: int) -> dict[str, Any]:
    """Overrides for Monte Carlo sample ``sample``, drawn from its own stream."""
    if mc.samples == 1 and not (mc.plant or mc.noise or mc.q0):
        return {}
    # default_rng([seed, sample]).integers(0, 2**31, size=2), spelt out: the same stream
    # and values (a test holds it to that), in half the time of a 10,000-run expansion
    rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence([mc.seed, sample])))
    plant_seed, noise_seed = int(rng.integers(2**31)), int(rng.integers(2**31))
    draws: dict[str, Any] = {}
    if mc.plant:
        draws["plant.uncertainty.mode"] = "uniform"
        draws["plant.uncertainty.seed"] = plant_seed
        draws["plant.uncertainty.fraction"] = mc.plant_fraction
    if mc.noise:
        draws["seed"] = noise_seed
    if mc.q0 is not None:
        low, high = np.array(mc.q0.low), np.array(mc.q0.high)
        draws["sim.q0"] = [float(x) for x in low + (high - low) * rng.uniform(size=len(low))]
    return draws
