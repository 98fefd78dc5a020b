"""Ensembles of dynamic surrogates: several models of one vessel, each on its own state.

Members differ by their identifier's seed (``random_state``, where it has one) and by a block
bootstrap of the training data: the training segments are cut into blocks of equal length
(``BOOTSTRAP_BLOCKS`` of them over all the training samples, at least ``MIN_BLOCK`` samples
each, on recorded trials four test-function supports of the weak form) and every member
trains on every block once plus as many drawn with replacement: block weights 1 + Poisson(1).
Whole blocks keep the successive samples a target is built from together and weigh a
different part of the envelope for each member, so the members disagree where the data tell
the dynamics least (Efron and Tibshirani 1993, the moving-block bootstrap; Lakshminarayanan et
al. 2017 for ensembles as a measure of a network's uncertainty). The plain bootstrap (weights
Poisson(1)) leaves about a third of the blocks out of each member, and with them part of a
condition the data hold once (a recipe's one fast turn in very shallow water): there each
member extrapolates and the members' mean flies worse than one model on all the data; with
every block kept it does not (``benchmarks/results/ensemble.json``). Validation segments are
shared: each member's early stopping and model selection see the same held-out runs.

The ensemble's state is the mean of the members' states (each integrated on its own, never
averaged back into them) and its uncertainty the sample standard deviation of the learned
velocities across members (``<name>_spread``).
"""

from __future__ import annotations

import numpy as np

from vesselfmu.plants import ConfigurationError

from .datasets import Dataset
from .dynamics import DynamicSurrogate, training_arrays, training_envelope
from .weak_form import support_samples

# The most members an ensemble may have.
MAXIMUM_MEMBERS = 50
BOOTSTRAP_BLOCKS = 200
MIN_BLOCK = 20  # samples


def bootstrap_blocks(segments: list[Dataset], rng: np.random.Generator, shortest: int = 2
                     ) -> list[Dataset]:
    """A block-bootstrap resample of ``segments`` (module docstring): every block of the
    segments once, then as many again drawn with replacement, each a contiguous piece of one
    segment of at least ``shortest`` samples (the weak form's test-function support on
    recorded trials: a block of B samples gives B - shortest + 1 rows, so blocks are four
    times that long, three quarters of their samples tested; at twice, members fit on too
    little of the trials and diverged)."""
    total = sum(len(s) for s in segments)
    length = max(MIN_BLOCK, total // BOOTSTRAP_BLOCKS, 4 * shortest)
    blocks = [segment.segment(start, min(start + length, len(segment)))
              for segment in segments for start in range(0, len(segment), length)
              if min(start + length, len(segment)) - start >= max(shortest, 2)]
    if not blocks:
        raise ConfigurationError("the training segments are too short to resample")
    return blocks + [blocks[i] for i in rng.integers(0, len(blocks), len(blocks))]


class EnsembleSurrogate:
    """``members`` (fitted :class:`DynamicSurrogate` of one vehicle and actuator settings) with
    the training envelope of the data they were drawn from (``envelope``: feature -> [min,
    max])."""

    def __init__(self, members: list[DynamicSurrogate], envelope: dict, blocks: int):
        if len(members) < 2:
            raise ConfigurationError(f"an ensemble needs at least 2 members, got {len(members)}")
        first = members[0]
        for member in members[1:]:
            if (member.vehicle.state_names != first.vehicle.state_names
                    or member.actuators != first.actuators):
                raise ConfigurationError("ensemble members must share the vehicle layout and "
                                         "actuator settings")
        self.members = list(members)
        self.vehicle, self.actuators = first.vehicle, first.actuators
        self.identifier, self.scaling = first.identifier, first.scaling
        self.envelope_ = envelope
        self.blocks = blocks

    @property
    def summary(self) -> dict:
        return {"members": len(self.members), "bootstrap_blocks_per_member": self.blocks,
                "member_summaries": [m.summary for m in self.members]}

    def predict(self, x: np.ndarray) -> np.ndarray:
        """The members' mean learned accelerations (one-step use; free runs integrate each
        member on its own state)."""
        return np.mean([m.predict(x) for m in self.members], axis=0)


def fit_ensemble(make_member, count: int, train: list[Dataset], validation: list[Dataset],
                 seed: int = 0, progress=None) -> EnsembleSurrogate:
    """``count`` members, member i = ``make_member(i)`` (an unfitted :class:`DynamicSurrogate`
    with its own seed) fitted on a block bootstrap of ``train`` drawn with ``seed`` + i."""
    if not (isinstance(count, int) and count >= 2):
        raise ConfigurationError(f"an ensemble needs an integer number of members >= 2, got "
                                 f"{count!r}")
    members, blocks = [], 0
    for i in range(count):
        member = make_member(i)
        # The weak form's test function is the whole training data's, whatever the blocks.
        seconds = member.test_function_width(train)
        shortest = 2 if seconds is None else support_samples(seconds, train[0].sample_time)
        resample = bootstrap_blocks(train, np.random.default_rng(seed + i), shortest)
        blocks = len(resample)

        def member_progress(fraction, message, i=i):
            if progress:
                progress((i + fraction) / count, f"member {i + 1}/{count}: {message}")

        members.append(member.fit(resample, validation, progress=member_progress,
                                  test_function_width=seconds))
    vehicle = members[0].vehicle
    return EnsembleSurrogate(members, training_envelope(training_arrays(train, vehicle)[0],
                                                        vehicle), blocks)
