"""The seed tree of a run: every random stream derived from (run seed, purpose, copy) by numpy's `SeedSequence`.

Scheme 2 (the current one, `SEED_SCHEME`): the stream of ``purpose`` for env copy ``i`` of the run with seed ``s``
is seeded with

    SeedSequence(entropy=s, spawn_key=(K(purpose), i)).generate_state(1, uint64)[0] >> 1      (a 63-bit int)

with ``K(purpose)`` the first 32 bits of the SHA-256 of the purpose's name (`PURPOSES`). `SeedSequence` hashes the
entropy and the spawn key together, so two runs of different seeds share no stream, copies of one run share none,
and no evaluation stream equals a training stream: this is numpy's own recipe for independent parallel streams
(the *spawn key* of numpy's guide to parallel random number generation), applied to a key that names what the
stream is for instead of a spawning order, so adding a stream never moves the others. EnvPool takes 32-bit signed
seeds, so its batches fold each seed to 31 bits (`tasks.highway.pool`); two of the few thousand streams of a suite
then coincide with probability below 1e-2 (a birthday bound over 2^31), and never by construction.

Scheme 1 (runs made before scheme 2: their manifests carry no ``seed_scheme``) seeded copy ``i`` with ``s + i`` for
training and ``s + 1,000,003 + i`` for evaluation, and every other stream with ``s``: seeds ``s`` and ``s + 1``
shared all copies but one. It is kept only so that the committed runs of that scheme can still be re-made
(``rcpo-bench verify``); a sweep never reuses one of them for a run of the current scheme, as the scheme is part of
the config hash.
"""

from __future__ import annotations

import hashlib

import numpy as np

SEED_SCHEME = 2
SEED_SCHEMES = (1, 2)
PURPOSES = (
    "train-env",  # the env copies a learner trains on
    "eval-env",  # the env copies of the final evaluation episodes
    "torch",  # torch's global generator in training: network initialisation and sampled actions
    "learner",  # the learner's own numpy generator (DQN's exploration and replay sampling)
    "eval-policy",  # the sampled actions of the final policy in evaluation
    "probe-env",  # the env copies of DQN's greedy probe episodes in training (`baselines.dqn`, probe_episodes)
)
_LEGACY_EVAL_OFFSET = 1_000_003  # scheme 1's evaluation streams


def _purpose_key(purpose: str) -> int:
    if purpose not in PURPOSES:
        raise ValueError(f"unknown random stream {purpose!r} (known: {', '.join(PURPOSES)})")
    return int.from_bytes(hashlib.sha256(purpose.encode()).digest()[:4], "little")


def stream_seeds(seed: int, purpose: str, n: int = 1, scheme: int = SEED_SCHEME) -> list[int]:
    """The seeds of ``n`` copies of the stream ``purpose`` of the run seeded ``seed`` (module docstring).

    Raises:
        ValueError: for a negative seed, an unknown purpose or scheme.
    """
    if int(seed) < 0:
        raise ValueError(f"seed must be >= 0, got {seed}")
    key = _purpose_key(purpose)
    if scheme == 1:
        base = int(seed) + (_LEGACY_EVAL_OFFSET if purpose in ("eval-env", "eval-policy") else 0)
        return [base + i for i in range(n)]
    if scheme != 2:
        raise ValueError(f"seed_scheme {scheme!r} is not one of {SEED_SCHEMES}")
    return [
        int(np.random.SeedSequence(int(seed), spawn_key=(key, i)).generate_state(1, np.uint64)[0]) >> 1
        for i in range(n)
    ]


def stream_seed(seed: int, purpose: str, scheme: int = SEED_SCHEME) -> int:
    """The seed of the single stream ``purpose`` of the run seeded ``seed`` (copy 0 of `stream_seeds`)."""
    return stream_seeds(seed, purpose, 1, scheme)[0]
