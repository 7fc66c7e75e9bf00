"""Which frames a fit holds out: whole contiguous blocks, spread evenly over the recording.

The finger's fit (:func:`condyle.fit.finger.fit_finger`, which re-exports these) and the
hand's (:func:`condyle.fit.hand.fit_hand`, its validation) hold out the same frames, so
that neither fit imports the other for it.
"""

from __future__ import annotations

import numpy as np

from ..errors import CondyleError

__all__ = ["HOLDOUT", "HOLDOUT_BLOCKS", "holdout_frames"]

#: Default fraction of frames held out.
HOLDOUT = 0.2
#: Number of contiguous blocks the held-out frames are drawn from.
HOLDOUT_BLOCKS = 20


def holdout_frames(n_frames, fraction=HOLDOUT, n_blocks=HOLDOUT_BLOCKS):
    """Which frames to hold out: whole contiguous blocks, spread evenly over the recording.

    Parameters
    ----------
    n_frames : int
        Number of frames.
    fraction : float
        Fraction of the blocks held out, in [0, 1).
    n_blocks : int
        The recording is cut into this many blocks of consecutive frames.

    Returns
    -------
    ndarray of bool, shape (n_frames,)
        True for held-out frames.

    Examples
    --------
    >>> holdout_frames(10, 0.2, n_blocks=5).astype(int)
    array([0, 0, 0, 0, 1, 1, 0, 0, 0, 0])
    """
    if not 0 <= fraction < 1:
        raise CondyleError(f"Expected `holdout` to be in [0, 1), got {fraction!r}.")
    n_frames = int(n_frames)
    n_blocks = max(1, min(int(n_blocks), n_frames))
    block = np.arange(n_frames) * n_blocks // max(n_frames, 1)
    n_held = round(fraction * n_blocks)
    held = np.zeros(n_blocks, dtype=bool)
    if n_held:
        # The middle of each of n_held equal stretches: evenly spread, deterministic.
        held[((2 * np.arange(n_held) + 1) * n_blocks) // (2 * n_held)] = True
    return held[block]
