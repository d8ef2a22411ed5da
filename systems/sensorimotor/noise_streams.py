"""Standard normal draws per scenario and control sample, independent of the batch a scenario runs in.

Scenario i's draw at sample k is a pure function of its key (the study's seed
and the scenario's draw index), the stream's name and k: block b = k // BLOCK
of BLOCK samples comes from numpy's default generator seeded with
SeedSequence([seed, index, crc32(name), b]). So the draws do not depend on
which other scenarios share the batch, nor on how long a run is.
"""

from __future__ import annotations

import zlib

import numpy as np

#: Samples per generated block.
BLOCK = 1000


def block_draws(keys: np.ndarray, name: str, block: int, width: int) -> np.ndarray:
    """(N, BLOCK, width) standard normal draws of block ``block`` for each key.

    Parameters
    ----------
    keys : int array (N, 2)
        Per scenario (the study's seed, the scenario's draw index).
    name : str
        The stream's name ("sensory", "motor").
    block : int
        The block index, >= 0.
    width : int
        Channels per sample.
    """
    tag = zlib.crc32(name.encode())
    out = np.empty((len(keys), BLOCK, width))
    for i, (seed, index) in enumerate(np.asarray(keys, dtype=np.int64)):
        rng = np.random.default_rng(np.random.SeedSequence([int(seed), int(index), tag, int(block)]))
        out[i] = rng.standard_normal((BLOCK, width))
    return out


class NoiseStream:
    """The draws of one named stream for a batch of keys, one block held at a time.

    Parameters
    ----------
    name : str
        The stream's name.
    width : int
        Channels per sample.
    """

    def __init__(self, name: str, width: int):
        self.name, self.width = name, width
        self._held: tuple[bytes, int, np.ndarray] | None = None

    def at(self, keys: np.ndarray, sample: int) -> np.ndarray:
        """(N, width) draws of sample ``sample`` for each key (a pure function of its arguments).

        Parameters
        ----------
        keys : int array (N, 2)
            Per scenario (seed, draw index).
        sample : int
            The control sample k, >= 0.
        """
        keys = np.asarray(keys, dtype=np.int64)
        block, offset = divmod(int(sample), BLOCK)
        tag = keys.tobytes()
        if self._held is None or self._held[0] != tag or self._held[1] != block:
            self._held = (tag, block, block_draws(keys, self.name, block, self.width))
        return self._held[2][:, offset, :]
