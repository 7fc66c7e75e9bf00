"""Tracking: the inverse kinematics of a recorded fingertip path, checked against the whole finger.

A recording of a finger's landmarks (metacarpal base, MCP, PIP, DIP,
fingertip per frame) gives a fingertip path. :func:`track` maps it into the
finger's frame, solves the IK of every frame's fingertip with the PIP-DIP
coupling as one path (:func:`condyle.ik.solve_path`: where a fingertip has
several in-limit solutions, consecutive frames stay on one branch), and
reports

* the fingertip error, ``|fk(theta) - target|`` (what the paper reports, and
  near zero wherever the target is reachable: the IK is exact);
* beyond the paper, the error of the PIP and DIP that the solved angles put
  where the recording measured them (:meth:`Finger.landmarks`). The IK never
  saw those points, so this is the real test of a kinematic model: a finger
  that reaches the tip with the wrong posture fails it. It also exposes an
  ill-conditioned IK: theta1 comes from the fingertip alone (eq. (10)), and
  when a curled finger brings the tip near the palm's y axis a fraction of a
  millimetre there turns the whole finger sideways.

Two mappings into the finger's frame:

* a rigid transform or one per frame, e.g. from
  :func:`~condyle.fit.register.register_finger` or a
  :class:`~condyle.fit.finger.FingerFit` (``mapping=fit.transform``);
* ``mapping="paper"``, the authors' own: every landmark minus the frame's MCP,
  plus :data:`PAPER_OFFSET` (y + 65, z + 140 mm), no rotation, used with the
  paper's simulation finger. The device's axes are then taken as
  the finger's, which they are not.

A finger only: a hand's recorded tips, once in the hand's frame, are solved as one path by
:func:`condyle.ik.solve_path` (the hand's :func:`~condyle.ik.hand.solve_hand_path`); the hand
frame itself comes from its markers (:func:`condyle.fit.hand.fit_hand`), not from landmarks.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, cast

import numpy as np

from ._validation import CondyleError, as_markers
from .finger import JOINT_NAMES, LANDMARK_NAMES, Finger
from .fit.hand_anatomy import LimitReport
from .io.selection import parse_frames, select_markers
from .results import Result, deprecated_alias, root_mean_square

if TYPE_CHECKING:
    from collections.abc import Sequence

    from ._typing import ArrayLike
    from .io import Recording

__all__ = [
    "PAPER_OFFSET",
    "TRACK_COLUMNS",
    "TrackResult",
    "landmark_recording",
    "paper_mapping",
    "parse_frames",
    "track",
]

#: The authors' offset added to (landmark - MCP), mm: x, y + 65, z + 140.
PAPER_OFFSET = (0.0, 65.0, 140.0)
#: Columns of :meth:`TrackResult.table` (mm and rad): the joints' angles theta1..theta4
#: (the paper's), then the same as bone-to-bone angles (:meth:`Finger.to_anatomical`).
TRACK_COLUMNS = (
    "frame",
    "theta1_rad", "theta2_rad", "theta3_rad", "theta4_rad",
    "mcp_abduction_bone_rad", "mcp_flexion_bone_rad", "pip_flexion_bone_rad",
    "dip_flexion_bone_rad",
    "target_x_mm", "target_y_mm", "target_z_mm",
    "tip_x_mm", "tip_y_mm", "tip_z_mm",
    "tip_error_mm", "pip_error_mm", "dip_error_mm",
    "converged", "within_limits",
)
_MCP, _PIP, _DIP, _TIP = 1, 2, 3, 4


def paper_mapping(landmarks: ArrayLike) -> np.ndarray:
    """The authors' mapping: each landmark minus its frame's MCP, plus :data:`PAPER_OFFSET`.

    Parameters
    ----------
    landmarks : array_like, shape (n_frames, 5, 3)
        Landmarks in the device's frame, mm.

    Returns
    -------
    ndarray, shape (n_frames, 5, 3)
        The same points "in the finger's frame" as the paper took them: MCP at
        (0, 65, 140), no rotation, mm.

    Examples
    --------
    >>> lm = np.zeros((1, 5, 3)); lm[0, 1] = [1.0, 2.0, 3.0]; lm[0, 4] = [1.0, 2.0, -57.0]
    >>> paper_mapping(lm)[0, [1, 4]]
    array([[  0.,  65., 140.],
           [  0.,  65.,  80.]])
    """
    lm = as_markers(landmarks, "landmarks", n_markers=5)
    return lm - lm[:, _MCP:_MCP + 1] + np.asarray(PAPER_OFFSET)


@dataclass(frozen=True, eq=False)
class TrackResult(Result):
    """A recorded fingertip path solved by IK, and the whole finger compared with the recording.

    Attributes
    ----------
    frames : ndarray of int, shape (n,)
        1-based frame numbers in the recording.
    mapping : str
        ``"paper"`` or ``"transform"``.
    finger : Finger
        The finger used.
    theta : ndarray, shape (n, 4)
        Solved angles, rad (coupled: theta4 = theta3 / alpha).
    target : ndarray, shape (n, 3)
        The recorded fingertip in the finger's frame, mm.
    tip : ndarray, shape (n, 3)
        The model's fingertip at ``theta``, mm.
    tip_error : ndarray, shape (n,)
        ``|tip - target|``, mm.
    recorded : ndarray, shape (n, 5, 3)
        All landmarks in the finger's frame, mm.
    predicted : ndarray, shape (n, 5, 3)
        The model's landmarks at ``theta``, mm.
    landmark_error : ndarray, shape (n, 5)
        ``|predicted - recorded|`` per landmark (:data:`~condyle.LANDMARK_NAMES`), mm.
    converged, within_limits : ndarray of bool, shape (n,)
        From the IK.
    ik : IKResult
        The IK's own result.
    message : str
        One line.

    ``rms`` is the fingertip's rms error, mm (``tip_rms`` its deprecated name);
    ``success`` that the IK converged on every frame.
    """

    frames: np.ndarray
    mapping: str
    finger: Finger
    theta: np.ndarray
    target: np.ndarray
    tip: np.ndarray
    tip_error: np.ndarray
    recorded: np.ndarray
    predicted: np.ndarray
    landmark_error: np.ndarray
    converged: np.ndarray
    within_limits: np.ndarray
    ik: object
    message: str

    @property
    def rms(self):
        """RMS fingertip error, mm."""
        return root_mean_square(self.tip_error)

    tip_rms = deprecated_alias("rms", "tip_rms")

    @property
    def success(self):
        """True when the IK converged on every frame."""
        return bool(np.all(self.converged))

    @property
    def landmark_rms(self):
        """RMS error per landmark, ``(5,)`` mm."""
        return np.sqrt(np.mean(self.landmark_error**2, axis=0))

    @property
    def pip_rms(self):
        """RMS distance of the predicted PIP from the recorded one, mm."""
        return float(self.landmark_rms[_PIP])

    @property
    def dip_rms(self):
        """RMS distance of the predicted DIP from the recorded one, mm."""
        return float(self.landmark_rms[_DIP])

    def summary(self):
        """A few lines for people."""
        n = len(self.frames)
        return "\n".join([
            # The message's numbers are the lines below: said once.
            f"frames {self.frames[0]}-{self.frames[-1]} ({n}), mapping {self.mapping}:",
            f"  fingertip error: rms {self.rms:.3f} mm, max {self.tip_error.max():.3f} mm",
            f"  PIP error: rms {self.pip_rms:.3f} mm, max {self.landmark_error[:, _PIP].max():.3f}"
            f" mm; DIP error: rms {self.dip_rms:.3f} mm, "
            f"max {self.landmark_error[:, _DIP].max():.3f} mm",
            f"  IK converged {int(self.converged.sum())} of {n}, "
            f"within the joint limits {int(self.within_limits.sum())} of {n}",
            "  " + self.limits.summary(verb="beyond"),
        ])

    def to_dict(self):
        """The summary numbers as plain Python types (for JSON)."""
        return {
            "frames": [int(self.frames[0]), int(self.frames[-1])],
            "n_frames": len(self.frames),
            "mapping": self.mapping,
            "paper_parameters_mm": [float(v) for v in self.finger.to_paper()],
            "alpha": float(self.finger.alpha),
            "tip_rms_mm": self.rms,
            "tip_max_mm": float(self.tip_error.max()),
            "landmark_rms_mm": dict(
                zip(LANDMARK_NAMES, (float(v) for v in self.landmark_rms), strict=True)
            ),
            "landmark_max_mm": dict(
                zip(LANDMARK_NAMES, (float(v) for v in self.landmark_error.max(axis=0)),
                    strict=True)
            ),
            "n_converged": int(self.converged.sum()),
            "n_within_limits": int(self.within_limits.sum()),
            "limits": self.limits.to_dict(),
            "message": self.message,
        }

    @property
    def angles(self):
        """The solved poses as bone-to-bone angles ``(n, 4)`` rad (:mod:`condyle.anatomy`)."""
        return self.finger.to_anatomical(self.theta)

    @property
    def limits(self):
        """Per frame and joint, how far each bone-to-bone angle lies beyond the finger's
        limits (:class:`~condyle.fit.hand_anatomy.LimitReport`; the paper's finger keeps
        the paper's limits)."""
        return LimitReport.of(self.angles, self.finger.anatomical_limits, JOINT_NAMES)

    def table(self):
        """Per-frame numbers as ``(columns, values (n, len(columns)))`` (:data:`TRACK_COLUMNS`)."""
        values = np.column_stack([
            self.frames, self.theta, self.angles, self.target, self.tip, self.tip_error,
            self.landmark_error[:, _PIP], self.landmark_error[:, _DIP],
            self.converged, self.within_limits,
        ]).astype(float)
        return TRACK_COLUMNS, values


def landmark_recording(landmarks: Recording | ArrayLike, name: str = "landmarks") -> Recording:
    """``landmarks`` as a :class:`~condyle.io.Recording` of the five landmarks.

    Parameters
    ----------
    landmarks : Recording or array_like, shape (n_frames, 5, 3)
        A recording (e.g. :func:`~condyle.io.read_leap`'s) of metacarpal base,
        MCP, PIP, DIP and fingertip, or its positions, mm (NaN: dropped).

    Returns
    -------
    Recording
        The recording itself (its five markers taken in that order, whatever
        their names), or a new one named :data:`~condyle.LANDMARK_NAMES`.

    Examples
    --------
    >>> rec = landmark_recording(np.zeros((2, 5, 3)))
    >>> rec.shape, rec.names[4]
    ((2, 5, 3), 'tip')
    """
    from .io import Recording  # lazy: io: 14 more modules, loaded only when this runs

    if isinstance(landmarks, Recording):
        as_markers(landmarks.markers, name, n_markers=5)
        return landmarks
    return Recording(as_markers(landmarks, name, n_markers=5), LANDMARK_NAMES)


def _mapped(seg, n_total, first, mapping):
    """The frames of ``seg`` (a recording's frames from ``first``, 1-based, of ``n_total``)
    in the finger's frame, ``(n, 5, 3)`` mm, and the mapping's name."""
    # lazy: fit.register loads scipy, only when this runs
    from .fit.register import apply_transform, register_finger

    if isinstance(mapping, str):
        if mapping != "paper":
            raise CondyleError(
                f"Expected `mapping` to be 'paper' or a (4, 4) or (n_frames, 4, 4) transform, "
                f"got {mapping!r}."
            )
        return paper_mapping(seg.markers), "paper"
    T = register_finger(seg.markers).transform if mapping is None else np.asarray(
        mapping, dtype=float)
    n = seg.n_frames
    if T.shape == (4, 4):
        return apply_transform(T, seg.markers), "transform"
    if T.shape == (n_total, 4, 4):
        return apply_transform(T[first - 1:first - 1 + n, None], seg.markers), "transform"
    if T.shape == (n, 4, 4):
        return apply_transform(T[:, None], seg.markers), "transform"
    raise CondyleError(
        f"Expected `mapping` to have shape (4, 4) or ({n_total}, 4, 4), got {T.shape}."
    )


def _solve(finger, targets, method, continuous, ik_options):
    """The IK of the path; where no pose within the limits reaches a target, the one beyond."""
    # The tracking chooses between the methods itself (a path, or each frame apart), and
    # calls them, as condyle.ik.methods.solve_finger does: it stands beside that dispatch.
    # lazy: ik loads numba's compiled kernels, scipy, only when this runs
    from .ik.arguments import check_method
    from .ik.newton import solve_newton
    from .ik.path import solve_path
    from .ik.pcl import solve_pcl

    check_method(method)
    if method == "optimize":
        # lazy: optimize loads scipy, only when used
        from .ik.optimize import solve_optimize

        per_frame = solve_optimize
    else:
        per_frame = solve_pcl if method == "pcl" else solve_newton

    def solve(**extra):
        if method == "newton" and continuous:
            return solve_path(finger, targets, **ik_options, **extra)
        return per_frame(finger, targets, **ik_options, **extra)

    res = solve()
    if method == "newton" and "respect_limits" not in ik_options and not res.success:
        # The limits are the paper's, not the subject's: where no pose within them
        # reaches the target, take the one beyond them (flagged by within_limits).
        free = solve(respect_limits=False)
        take = ~res.converged & (free.residual < res.residual)
        if take.any():
            theta = np.where(take[:, None], free.theta, res.theta)
            res = type(res).build(finger, theta, targets, limits=finger.limits, method=method,
                                  tol=res.tol, iterations=res.iterations + free.iterations,
                                  reachable=res.reachable | free.converged
                                  if res.reachable is not None else None)
    return res


def track(finger: Finger, landmarks: Recording | ArrayLike, *,
          markers: Sequence[str] | None = None,
          mapping: str | ArrayLike | None = None, frames: str | Sequence[int] | None = None,
          method: str = "newton", continuous: bool = True, **ik_options: Any) -> TrackResult:
    """Solve the IK of a recorded fingertip path and compare the whole finger with the recording.

    Parameters
    ----------
    finger : Finger
        The finger (e.g. ``fit_finger(...).finger``); its ``alpha`` couples
        the PIP and DIP in the IK.
    landmarks : Recording or array_like, shape (n_frames, 5, 3)
        Metacarpal base, MCP, PIP, DIP and fingertip in the device's frame, mm
        (e.g. :func:`~condyle.io.read_leap`'s recording).
    markers : sequence of 5 str, optional
        A recording's names of those five, picked by name
        (:func:`condyle.io.selection.select_markers`); default its five markers in
        their order.
    mapping : "paper" or array_like, shape (4, 4) or (n_frames, 4, 4), optional
        Device -> finger frame: a transform (rigid, or one per frame of
        ``landmarks``), or ``"paper"`` for the authors' mapping
        (:func:`paper_mapping`). Default: :func:`~condyle.fit.register.register_finger`
        of the selected frames (one rigid transform).
    frames : str or tuple of int, optional
        The frames to track, ``"A:B"`` or ``(A, B)``, 1-based and inclusive
        (:func:`parse_frames`); default all.
    method : str
        IK method (:func:`condyle.ik.solve`); default ``"newton"``.
    continuous : bool
        With ``"newton"``, solve the frames as one path
        (:func:`condyle.ik.solve_path`, the default): a frame whose solution
        jumps from the previous frame's by more than
        :data:`condyle.ik.path.MAX_JUMP` (20 degrees over the four angles)
        takes an exact solution near the previous frame's where one exists,
        so that the finger stays on one branch where a fingertip has several
        in-limit solutions. False solves every frame on its own.
    **ik_options
        Passed to :func:`condyle.ik.solve` (or :func:`condyle.ik.solve_path`,
        which takes ``theta0``, a pose near the first frame, ``max_jump``
        and the Newton options). With ``"newton"`` and no
        ``respect_limits`` given, targets that no pose within the joint limits
        reaches are solved again with the limits ignored (the limits are the
        paper's, not the subject's): such poses are returned and flagged
        (``within_limits`` False), not refused.

    Returns
    -------
    TrackResult

    Raises
    ------
    CondyleError
        On bad shapes, frames or mapping, or frames with missing landmarks.

    Examples
    --------
    >>> finger = Finger.paper().replace(alpha=1.5)
    >>> theta = finger.couple([0.1, 0.0, -0.1], [0.3, 0.5, 0.7], [0.6, 0.9, 1.2])
    >>> res = track(finger, finger.landmarks(theta), mapping=np.eye(4))
    >>> bool(res.tip_error.max() < 1e-6), bool(res.landmark_error.max() < 1e-6)
    (True, True)
    """
    if not isinstance(finger, Finger):
        # lazy: hand: loaded only to say where a hand's path is solved
        from .hand.model import Hand

        where = (" (a hand's recorded tips in its frame: condyle.ik.solve_path(hand, targets))"
                 if isinstance(finger, Hand) else "")
        raise CondyleError(f"Expected `finger` to be a Finger, got {type(finger).__name__}"
                           f"{where}.")
    if not isinstance(continuous, bool | np.bool_):
        raise CondyleError(f"Expected `continuous` to be True or False, got {continuous!r}.")
    # (select_markers refuses anything but a Recording: the cast is the type checker's)
    rec = landmark_recording(landmarks if markers is None else select_markers(
        cast("Recording", landmarks), markers, hint="expected the five landmarks, base to tip"))
    first, last = (parse_frames(frames, rec.n_frames) if frames is not None
                   else (1, rec.n_frames))
    if rec.n_frames == 0:
        raise CondyleError("Expected `landmarks` to hold at least one frame, got 0.")
    seg = rec.select(frames=slice(first - 1, last))
    missing = ~seg.valid_frames
    if missing.any():
        raise CondyleError(
            f"Frame {first + int(np.argmax(missing))} has missing landmarks; track frames where "
            "all five are present."
        )
    recorded, name = _mapped(seg, rec.n_frames, first, mapping)
    res = _solve(finger, recorded[:, _TIP], method, continuous, ik_options)
    predicted = finger.landmarks(res.theta)
    error = np.linalg.norm(predicted - recorded, axis=-1)
    n = recorded.shape[0]
    pip = float(np.sqrt(np.mean(error[:, _PIP] ** 2)))
    dip = float(np.sqrt(np.mean(error[:, _DIP] ** 2)))
    tip = float(np.sqrt(np.mean(res.residual**2)))
    message = (
        f"{method} IK of {n} fingertips: rms error tip {tip:.3f} mm, PIP {pip:.3f} mm, "
        f"DIP {dip:.3f} mm; {int(res.within_limits.sum())} of {n} poses within the limits"
    )
    return TrackResult(
        frames=np.arange(first, last + 1),
        mapping=name,
        finger=finger,
        theta=res.theta,
        target=recorded[:, _TIP],
        tip=res.tip,
        tip_error=res.residual,
        recorded=recorded,
        predicted=predicted,
        landmark_error=error,
        converged=np.asarray(res.converged),
        within_limits=np.asarray(res.within_limits),
        ik=res,
        message=message,
    )
