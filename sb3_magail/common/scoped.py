"""Process-wide settings, set for one block and restored after it.

torch's intra-op threads, numpy's and torch's global random generators, and environment variables belong to the
process, not to a library call: a cell of the grid, the demo or a pool of workers sets them for its own work
only, with these context managers, and leaves the caller's process as it found it.
"""

from __future__ import annotations

import os
from collections.abc import Iterator, Mapping
from contextlib import contextmanager

import numpy as np
import torch as th


@contextmanager
def torch_threads(n: int) -> Iterator[None]:
    """torch's intra-op threads set to ``n`` inside the block, the previous count restored after it."""
    before = th.get_num_threads()
    th.set_num_threads(n)
    try:
        yield
    finally:
        th.set_num_threads(before)


@contextmanager
def global_random_state() -> Iterator[None]:
    """numpy's global generator and torch's CPU generator restored after the block to their state before it."""
    numpy_state = np.random.get_state()  # noqa: NPY002 (the global generator is what is restored)
    torch_state = th.random.get_rng_state()
    try:
        yield
    finally:
        np.random.set_state(numpy_state)  # noqa: NPY002
        th.random.set_rng_state(torch_state)


@contextmanager
def environment_defaults(values: Mapping[str, str]) -> Iterator[None]:
    """``os.environ`` with ``values`` for the variables not set already, inside the block only (for child
    processes started in it, which copy the environment when they start)."""
    added = {key: value for key, value in values.items() if key not in os.environ}
    os.environ.update(added)
    try:
        yield
    finally:
        for key in added:
            os.environ.pop(key, None)


__all__ = ["environment_defaults", "global_random_state", "torch_threads"]
