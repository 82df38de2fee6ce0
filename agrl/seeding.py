"""Independent random streams of a run, all derived from its one ``seed``.

A run's ``seed`` is the root of a tree of numpy ``SeedSequence``\\ s: each stage and each of
its consumers (the env, the collector, the goal sampler, torch's global generator, ...) gets
its own child, keyed by their names. Two consumers of one run, or the same consumer of two
runs with different seeds, never share a stream (``seed + 1`` would make seed 1's first
stream seed 0's second), and the same seed always gives the same streams.

The one stream deliberately shared by every run is evaluation's: the held-out targets come
from ``learn.eval_seed``, so that every run is measured on the same targets.

Example:
    >>> from agrl.seeding import stream_seed
    >>> stream_seed(0, "learn", "env") == stream_seed(0, "learn", "env")
    True
    >>> stream_seed(0, "learn", "env") != stream_seed(1, "learn", "env")
    True
"""

from __future__ import annotations

import zlib

import numpy as np
import torch

# Each stage's consumers of randomness: the names stream_seed accepts.
STREAMS: dict[str, tuple[str, ...]] = {
    "explore": ("torch", "collector", "uniform"),
    "discover": ("torch", "fit", "metrics", "figure", "prior_fit"),
    "learn": ("torch", "env", "goals", "guide", "prior_fit"),
    "distill": ("torch", "env", "goals", "dagger"),
}


def _name_key(name: str) -> int:
    """A stable integer for a name (``hash`` is salted per process)."""
    return zlib.crc32(name.encode())


def stream_seed(seed: int, stage: str, consumer: str) -> int:
    """The seed of ``consumer``'s stream in ``stage`` of the run seeded ``seed``.

    Args:
        seed: the run's seed (a non-negative integer).
        stage: a key of :data:`STREAMS`.
        consumer: one of ``STREAMS[stage]``.

    Returns:
        A 63-bit integer, for ``torch.Generator.manual_seed`` or an env's ``set_seed``.

    Raises:
        ValueError: a negative seed, or a stage or consumer not in :data:`STREAMS`.
    """
    if consumer not in STREAMS.get(stage, ()):
        raise ValueError(f"no random stream {consumer!r} in stage {stage!r}: see STREAMS")
    if seed < 0:
        raise ValueError(f"seed={seed}: expected a non-negative integer")
    sequence = np.random.SeedSequence(seed, spawn_key=(_name_key(stage), _name_key(consumer)))
    return int(sequence.generate_state(1, np.uint64)[0] >> np.uint64(1))


def spawn_seeds(seed: int, n: int) -> list[int]:
    """``n`` independent 63-bit seeds spawned from ``seed`` (for one consumer's parts)."""
    return [int(s) for s in np.random.SeedSequence(seed).generate_state(n, np.uint64) >> 1]


def stream_generator(
    seed: int, stage: str, consumer: str, device: str | torch.device = "cpu"
) -> torch.Generator:
    """A torch generator on ``device`` seeded with :func:`stream_seed`."""
    return torch.Generator(device=device).manual_seed(stream_seed(seed, stage, consumer))


def seed_torch(seed: int, stage: str) -> None:
    """Seeds torch's global generator (parameter initialisation, TorchRL's exploration noise
    and random actions) with the stage's ``"torch"`` stream."""
    torch.manual_seed(stream_seed(seed, stage, "torch"))
