"""OpenSim scaling of a generic exported hand to a fitted one: the ScaleTool setup.

A hand :func:`condyle.fit.hand.fit_hand` fits is its starting (generic,
anthropometric) hand with the palm's lengths times a scale ``s`` and each
digit's, ellipses included, times its own factor (``s`` times the digit's
correction). OpenSim's ``ScaleTool`` scales a model by body: so the generic
hand, exported with the fit's skin markers moved onto it (:func:`generic_fit`),
scales to the fitted hand with one factor for the palm and one for every body
of a digit. :func:`write_scale_setup` has OpenSim measure those factors
itself, from the static frames of a TRC: pairs of the fit's landmarks (joint
centres, written beside the skin markers as virtual markers by
:func:`static_markers`, as OpenSim's users add functional joint centres) within
the palm and within each digit (:func:`scale_measurements`). A digit scaled
whole is similar to itself, so at the same state its landmarks' distances are
the generic ones times its factor: the generic model's default pose is the
fit's first frame coupled (each DIP on its PIP, as OpenSim's model holds it),
and so are the static frame's landmarks. OpenSim scales a joint's translations
by its parent body's factor: every joint of a digit has a parent of the same
digit (a finger's metacarpal, the thumb's CMC body), and each digit's first
joint sits on the palm by a placement the palm's factor scales, so no joint
mixes two factors.
"""

from __future__ import annotations

import dataclasses
import itertools
import xml.etree.ElementTree as ET

import numpy as np

from ..errors import CondyleError
from ..fit.hand_result import HandFit
from ..hand.handfile import scale_hand
from ..hand.model import Hand
from ..hand.points import DIGIT_NAMES, FINGER_NAMES
from ..io import Recording
from .handskeleton import HandSkeleton
from .opensim_ik import time_range_text
from .skeleton import LANDMARK_PREFIX
from .xmlfile import DOCUMENT_VERSION, write_xml
from .xmlfile import setup_element as element

__all__ = ["SCALE_MATCH_MM", "digit_scales", "generic_fit", "scale_measurements",
           "static_markers", "write_scale_setup"]

#: A fitted hand is a scaling of the generic one when their landmarks agree to this, mm.
SCALE_MATCH_MM = 1e-6
#: The states (fractions of each range) the hands are compared at.
_CHECK_STATES = (0.0, 0.37, 0.81)


def _fitted(fit):
    if not isinstance(fit, HandFit):
        raise CondyleError(f"Expected `fit` to be a HandFit, got {type(fit).__name__}.")
    return fit


def digit_scales(hand, generic):
    """The palm's scale and each digit's that take ``generic`` to ``hand``.

    Parameters
    ----------
    hand, generic : Hand
        The fitted hand, and the hand it was fitted from (the same side).

    Returns
    -------
    palm : float
        The palm's lengths' factor (the digits' placements on it).
    digits : ndarray, shape (5,)
        Each digit's lengths' factor, thumb first (every bone and semi-axis).

    Raises
    ------
    CondyleError
        When ``hand`` is not ``generic`` scaled so (its landmarks differ from the
        scaled generic hand's by more than :data:`SCALE_MATCH_MM` at a few states).
    """
    for name, h in (("hand", hand), ("generic", generic)):
        if not isinstance(h, Hand):
            raise CondyleError(f"Expected `{name}` to be a Hand, got {type(h).__name__}.")
    palm = float(np.linalg.norm(hand.origins) / np.linalg.norm(generic.origins))
    digits = np.array([getattr(hand, d).proximal / getattr(generic, d).proximal
                       for d in DIGIT_NAMES])
    scaled = scale_hand(generic, palm, digits / palm)
    lo, hi = generic.limits.T
    worst = max(float(np.abs(hand.landmarks(lo + f * (hi - lo)) -
                             scaled.landmarks(lo + f * (hi - lo))).max())
                for f in _CHECK_STATES)
    if hand.side != generic.side or not worst <= SCALE_MATCH_MM:
        raise CondyleError(f"Expected `hand` to be `generic` with its palm and each digit "
                           f"scaled (as fit_hand fits one); its landmarks are {worst:.3g} mm "
                           f"from the nearest such hand's.")
    return palm, digits


def generic_fit(fit, generic):
    """The fit carried by the generic hand: its skin markers moved onto ``generic``.

    Parameters
    ----------
    fit : HandFit
    generic : Hand
        The hand ``fit`` started from (:func:`digit_scales` checks it).

    Returns
    -------
    HandFit
        ``fit`` with ``hand = generic``, each skin marker's offset divided by
        its body's scale (the point on the generic bone that scales to it) and
        the states coupled (each DIP at its PIP's coupling, which the fit holds
        only nearly and OpenSim's model exactly), for
        :func:`condyle.export.to_osim`: the generic model to scale, posed at the
        fit's first frame as OpenSim assembles it (an uncoupled default pose
        would be moved, and the distances across each DIP with it).
    """
    fit = _fitted(fit)
    palm, digits = digit_scales(fit.hand, generic)
    factor = np.array([palm if f == "hand" else digits[DIGIT_NAMES.index(f.split(":")[0])]
                       for f in fit.frames])
    q = fit.q.copy()
    ok = np.isfinite(q).all(axis=1)
    q[ok] = generic.couple(q[ok])
    return dataclasses.replace(fit, hand=generic, q=q, offsets=fit.offsets / factor[:, None])


def scale_measurements(hand):
    """OpenSim measurements of a hand's scales: name to (landmark pairs, bodies).

    The palm's from the wrist to each finger's MCP head (the digits' placements
    on the palm); each digit's from each of its landmarks to the next, its bodies
    all the digit's (:class:`~condyle.export.handskeleton.HandSkeleton`'s names).

    Parameters
    ----------
    hand : Hand

    Returns
    -------
    dict of str to (list of (str, str), list of str)
    """
    if not isinstance(hand, Hand):
        raise CondyleError(f"Expected `hand` to be a Hand, got {type(hand).__name__}.")
    sk = HandSkeleton.from_hand(hand)
    wrist = LANDMARK_PREFIX + "wrist"
    out = {"palm": ([(wrist, f"{LANDMARK_PREFIX}{f}_mcp") for f in FINGER_NAMES], ["palm"])}
    for d in DIGIT_NAMES:
        segs = [s for s in sk.segments if s.name.startswith(d + "_")]
        marks = [n for s in segs for n, _ in s.sites if n.startswith(LANDMARK_PREFIX)]
        out[d] = (list(itertools.pairwise(marks)), [s.name for s in segs])
    return out


def static_markers(fit, recording, frames):
    """The recording's skin markers on static frames, and the fit's landmarks beside them.

    Parameters
    ----------
    fit : HandFit
    recording : Recording
        What was fitted (``fit``'s frames are its rows).
    frames : slice or sequence of int
        The static frames (rows of the recording and the fit).

    Returns
    -------
    Recording
        The skin markers and the landmarks (``lm_*``, condyle's joint centres and
        tips in the laboratory, mm) of those frames, for :func:`condyle.io.write_trc`:
        the landmarks at the coupled states, as :func:`generic_fit` poses the model.
    """
    fit = _fitted(fit)
    rows = np.arange(len(fit.q))[frames]
    if rows.size == 0:
        raise CondyleError("Expected at least one static frame.")
    q, T = fit.q[rows], fit.hand_frames[rows]
    if not (np.isfinite(q).all() and np.isfinite(T).all()):
        raise CondyleError("Expected every static frame to have a state and a hand frame.")
    sk = HandSkeleton.from_hand(fit.hand)
    names = [n for n in sk.site_names() if n.startswith(LANDMARK_PREFIX)]
    local = sk.site_positions(fit.hand.couple(q))[:, [sk.site_names().index(n)
                                                      for n in names]]
    lab = np.einsum("nij,nkj->nki", T[:, :3, :3], local) + T[:, None, :3, 3]
    skin = recording.select(markers=list(fit.markers), frames=rows)
    return Recording(np.concatenate([skin.markers, lab], axis=1), [*skin.names, *names],
                     rate=recording.rate)


def write_scale_setup(path, model_file, marker_file, output_model, time_range, *,
                      measurements):
    """Write a ``ScaleTool`` setup that scales a generic hand by measured landmark pairs.

    Parameters
    ----------
    path : str or Path
        The setup file (``.xml``), written whole or not at all. OpenSim reads the
        other files relative to its folder.
    model_file, marker_file, output_model : str or Path
        The generic ``.osim`` (its default pose the static frames', e.g.
        ``to_osim(generic_fit(fit, generic), ...)``), the static ``.trc`` with the
        landmarks (:func:`static_markers`) and the scaled ``.osim`` to write.
    time_range : (float, float)
        The static frames' times in the TRC, s: OpenSim averages each pair's
        distance over them.
    measurements : dict
        :func:`scale_measurements`'s: name to (marker pairs, bodies); each body's
        three axes scale by its measurement's mean ratio.

    Masses scale with the bodies' volumes (OpenSim's ``preserve_mass_distribution``);
    the markers move with their bodies. No ``MarkerPlacer`` is written: the fit's
    offsets are already fitted over every frame, where placing would set each
    marker from the static frames alone (OpenSim 4.6 logs that placement is off
    at its error level, and its ``run()`` succeeds; a placer present but off
    makes ``run()`` return false).

    Returns
    -------
    dict
        The measurements written.
    """
    time_text = time_range_text(time_range)
    if not isinstance(measurements, dict) or not measurements:
        raise CondyleError("Expected `measurements` to be a dict of name to (pairs, bodies).")
    doc = ET.Element("OpenSimDocument", Version=DOCUMENT_VERSION)
    tool = element(doc, "ScaleTool", name="condyle_scale")
    element(tool, "mass", "-1")
    maker = element(tool, "GenericModelMaker")
    element(maker, "model_file", str(model_file))
    element(maker, "marker_set_file", "Unassigned")
    scaler = element(tool, "ModelScaler")
    element(scaler, "apply", "true")
    element(scaler, "scaling_order", "measurements")
    objects = element(element(scaler, "MeasurementSet"), "objects")
    for name, spec in measurements.items():
        try:
            pairs, bodies = spec
            pairs = [tuple(p) for p in pairs]
        except (TypeError, ValueError):
            raise CondyleError(f"Expected measurement {name!r} to be (pairs, bodies).") from None
        if not pairs or not bodies or any(len(p) != 2 for p in pairs):
            raise CondyleError(f"Expected measurement {name!r} to have marker pairs and "
                               f"bodies, got {spec!r}.")
        m = element(objects, "Measurement", name=name)
        element(m, "apply", "true")
        pair_set = element(element(m, "MarkerPairSet"), "objects")
        for a, b in pairs:
            element(element(pair_set, "MarkerPair"), "markers", f"{a} {b}")
        body_set = element(element(m, "BodyScaleSet"), "objects")
        for body in bodies:
            element(element(body_set, "BodyScale", name=body), "axes", "X Y Z")
    element(scaler, "marker_file", str(marker_file))
    element(scaler, "time_range", time_text)
    element(scaler, "preserve_mass_distribution", "true")
    element(scaler, "output_model_file", str(output_model))
    write_xml(path, doc)
    return measurements
