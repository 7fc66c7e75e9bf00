"""A hand fit repeated by the guides' commands, made once per test process.

The export guide and the hand guide both fit the first 1000 frames of the hand recording
with ``condyle hand fit`` (the same recording, frames and options; their outputs differ),
a fit of many seconds. tests/test_doc_commands.py runs both pages' commands as written,
with :func:`memoised` standing in for :func:`condyle.fit.hand.fit_hand`: a fit whose
arguments it has seen (the same recording's bytes, the same options) is the one made
before. The fit itself is tested by tests/test_hand_fit.py; each command's own work
(reading, writing, drawing) runs every time.
"""

from __future__ import annotations

import functools
import hashlib

import numpy as np

#: Types of the options a fit is remembered by (a fit given anything else, a hand or
#: a static recording, is made afresh).
PLAIN = (type(None), bool, int, float, str, slice)


def _plain(value):
    if isinstance(value, tuple | list):
        return all(_plain(v) for v in value)
    if isinstance(value, dict):
        return all(_plain(k) and _plain(v) for k, v in value.items())
    return isinstance(value, PLAIN)


def _key(recording, args, kwargs):
    """What a fit is remembered by; None where it is not."""
    if not (_plain(args) and _plain(kwargs)):
        return None
    markers = np.ascontiguousarray(recording.markers)
    return (hashlib.sha256(markers.tobytes()).hexdigest(), markers.shape,
            tuple(recording.names), recording.rate, repr(args), repr(sorted(kwargs.items())))


def memoised(fit_hand, fits):
    """``fit_hand`` remembering its fits in the dict ``fits`` (kept by the caller)."""

    @functools.wraps(fit_hand)
    def fit(recording, *args, **kwargs):
        key = _key(recording, args, kwargs)
        if key is None:
            return fit_hand(recording, *args, **kwargs)
        if key not in fits:
            fits[key] = fit_hand(recording, *args, **kwargs)
        return fits[key]

    return fit
