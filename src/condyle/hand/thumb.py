"""The thumb: a carpometacarpal joint of two skew axes, an MCP of two movements and an IP.

The thumb's base frame sits on the first CMC axis (in the trapezium): +z
along the metacarpal at rest, +y the way flexion moves it, x = y cross z.
The chain (see :mod:`condyle.kernels.thumb`)::

    T = Rx(-q1) Tz(d) Ra(q2) Rz(-k q1) Tz(L0 - d) J_abd(q3) Tz(-c2) J_fe(q4) Tz(L1) J_fe(q5) Tz(L2)

CMC flexion ``q1`` turns about the x axis; CMC abduction ``q2`` about an axis
``d`` mm further along the metacarpal (the common normal of the two axes),
at the angle ``g`` to the first: the two axes neither meet nor are
orthogonal. Hollister et al. (1992, J Orthop Res 10:454) located them in the
trapezium and the metacarpal base; Santos and Valero-Cuevas (2006, IEEE
Trans Biomed Eng 53:155) and Chang and Pollard (2008, IEEE Trans Biomed Eng
55(7):1897-1906)
report a mean separation near 4.6 mm and an angle near 87 degrees, the
defaults here. ``Rz(-k q1)`` is the metacarpal's conjunct pronation, ``k``
(:attr:`Thumb.cmc_pronation_coupling`) times CMC flexion, about its own long axis
(:meth:`Thumb.cmc_pronation`). The MCP's Ad/Ab and F/E and the IP are elliptic joints
(:class:`~condyle.EllipticJoint`); a circle is the special case.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from .._validation import CondyleError, as_finite_array
from ..anatomy import THUMB_LIMITS_DEG, thumb_map
from ..geometry import THUMB_DOF_NAMES, THUMB_FRAME_NAMES, check_length
from ..joint import ABDUCTION, FLEXION, EllipticJoint
from ..kernels.thumb import THUMB_FIELDS, thumb_frames

__all__ = [
    "CMC_ANGLE_DEG",
    "CMC_PRONATION_COUPLING",
    "CMC_SEPARATION",
    "THUMB_DOF_NAMES",
    "THUMB_FRAME_NAMES",
    "THUMB_LIMITS_DEG",
    "Thumb",
]

#: Separation of the two CMC axes along their common normal, mm (Chang and Pollard 2008).
CMC_SEPARATION = 4.6
#: Angle between the two CMC axes, degrees (Chang and Pollard 2008).
CMC_ANGLE_DEG = 87.0
#: Largest accepted deviation of the CMC angle from 90 degrees... and from 0: the axes
#: must be distinct (degrees).
_CMC_ANGLE_RANGE = (5.0, 175.0)
#: Active ranges of the CMC's flexion-extension and pronation-supination, degrees:
#: Chang and Pollard 2008 (24 subjects).
CMC_FE_RANGE_DEG, CMC_PS_RANGE_DEG = 76.0, 23.0
#: The first metacarpal's conjunct pronation per radian of CMC flexion, rad/rad. Linear,
#: pronation with flexion (Li and Tang 2007), but no coefficient could be found
#: published: the ratio of the two active ranges (pronation-supination spanned as
#: flexion-extension spans its own); see :meth:`Thumb.cmc_pronation`.
CMC_PRONATION_COUPLING = CMC_PS_RANGE_DEG / CMC_FE_RANGE_DEG
#: Largest magnitude of the pronation coupling accepted, rad/rad.
MAX_PRONATION_COUPLING = 2.0


@dataclass(frozen=True, eq=False)
class Thumb:
    """A thumb: two skew CMC axes, the metacarpal, an elliptic MCP (two movements) and IP.

    Parameters
    ----------
    cmc_separation : float
        Distance between the two CMC axes along their common normal, mm.
    cmc_angle : float
        Angle between the CMC flexion and abduction axes, rad.
    metacarpal : float
        From the first CMC axis to the MCP head's centre, mm (> separation).
    mcp_abduction : EllipticJoint
        MCP Ad/Ab (plane ``"abduction"``).
    mcp : EllipticJoint
        MCP F/E (plane ``"flexion"``); the chain shifts back by its ``along``.
    ip : EllipticJoint
        IP F/E.
    proximal, distal : float
        Phalanx lengths, mm (the distal to the tip).
    limits : array_like, shape (5, 2), optional
        ``[min, max]`` per movement (:data:`THUMB_DOF_NAMES`), rad, of the joints' own
        angles; default the image of the anatomical ranges
        (:data:`condyle.anatomy.THUMB_LIMITS_DEG`, sourced there) through this
        thumb's joints.
    cmc_pronation_coupling : float, optional
        The first metacarpal's conjunct pronation per radian of CMC flexion, rad/rad
        (default :data:`CMC_PRONATION_COUPLING`): a turn about the metacarpal's long
        axis after the two CMC axes, driven by CMC flexion, no degree of freedom of its
        own; 0 leaves the two skew axes alone.

    Examples
    --------
    >>> thumb = Thumb.default(metacarpal=46.0, proximal=36.0, distal=29.0)
    >>> np.round(thumb.tip(np.zeros(5)), 6) + 0.0   # 46 + 4.32 + 36 + 3.456 + 29
    array([  0.   ,   0.   , 118.776])
    >>> round(thumb.cmc_separation, 3), round(float(np.degrees(thumb.cmc_angle)), 3)
    (4.6, 87.0)
    """

    cmc_separation: float
    cmc_angle: float
    metacarpal: float
    mcp_abduction: EllipticJoint
    mcp: EllipticJoint
    ip: EllipticJoint
    proximal: float
    distal: float
    # None (the default) is replaced by the anatomical ranges' image in __post_init__,
    # so a Thumb's limits are always an array.
    limits: np.ndarray = None  # type: ignore[assignment]
    cmc_pronation_coupling: float = None  # type: ignore[assignment]

    def __post_init__(self):
        for name, plane in (("mcp_abduction", ABDUCTION), ("mcp", FLEXION), ("ip", FLEXION)):
            joint = getattr(self, name)
            if not isinstance(joint, EllipticJoint) or joint.plane != plane:
                raise CondyleError(f"Expected `{name}` to be an EllipticJoint of plane "
                                   f"{plane!r}, got {joint!r}.")
        for name in ("cmc_separation", "metacarpal", "proximal", "distal"):
            object.__setattr__(self, name, check_length(getattr(self, name), name))
        angle = float(as_finite_array(self.cmc_angle, "cmc_angle"))
        lo, hi = np.radians(_CMC_ANGLE_RANGE)
        if not lo <= angle <= hi:
            raise CondyleError(f"Expected `cmc_angle` to lie in [{lo:.4g}, {hi:.4g}] rad, "
                               f"got {angle!r}.")
        object.__setattr__(self, "cmc_angle", angle)
        if self.cmc_pronation_coupling is None:
            object.__setattr__(self, "cmc_pronation_coupling", CMC_PRONATION_COUPLING)
        k = float(as_finite_array(self.cmc_pronation_coupling, "cmc_pronation_coupling"))
        if not abs(k) <= MAX_PRONATION_COUPLING:
            raise CondyleError(f"Expected `cmc_pronation_coupling` to lie in "
                               f"[{-MAX_PRONATION_COUPLING:g}, {MAX_PRONATION_COUPLING:g}] "
                               f"rad/rad, got {k!r}.")
        object.__setattr__(self, "cmc_pronation_coupling", k)
        if not self.metacarpal > self.cmc_separation:
            raise CondyleError(f"Expected `metacarpal` ({self.metacarpal!r} mm) to exceed "
                               f"`cmc_separation` ({self.cmc_separation!r} mm).")
        if self.limits is None:  # the anatomical ranges' image (:mod:`condyle.anatomy`)
            object.__setattr__(self, "limits", thumb_map(self).limits_from_anatomical(
                np.radians(THUMB_LIMITS_DEG)))
        limits = as_finite_array(self.limits, "limits").copy()
        if limits.shape != (5, 2):
            raise CondyleError(f"Expected `limits` to have shape (5, 2), got {limits.shape}.")
        for k in range(5):
            if not limits[k, 0] < limits[k, 1]:
                raise CondyleError(f"Expected `limits` of thumb {THUMB_DOF_NAMES[k]} to be "
                                   f"ordered (min < max), got {limits[k].tolist()} rad.")
        limits.setflags(write=False)
        object.__setattr__(self, "limits", limits)

    @classmethod
    def default(cls, metacarpal, proximal, distal, *, elliptic=True, **changes):
        """A thumb of the given bone lengths (mm) with the literature's CMC axes.

        With ``elliptic`` its MCP and IP heads are ellipses flatter across than
        along (proportions of the finger's elliptic set), else circles.
        """
        r = 0.12 * proximal  # the head's radius, about an eighth of the bone
        across = 0.8 * r if elliptic else r
        fields = dict(cmc_separation=CMC_SEPARATION, cmc_angle=float(np.radians(CMC_ANGLE_DEG)),
                      metacarpal=metacarpal,
                      mcp_abduction=EllipticJoint(ABDUCTION, across, r),
                      mcp=EllipticJoint(FLEXION, across, r),
                      ip=EllipticJoint(FLEXION, 0.8 * across, 0.8 * r),
                      proximal=proximal, distal=distal)
        fields.update(changes)
        return cls(**fields)

    def replace(self, **changes):
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    def circular(self):
        """The same thumb with its MCP and IP joints made circles of radius ``along``."""
        return self.replace(mcp_abduction=self.mcp_abduction.circular(),
                            mcp=self.mcp.circular(), ip=self.ip.circular())

    @property
    def record(self):
        """The kernels' record, ``(12,)`` floats in the order of ``THUMB_FIELDS``."""
        values = {"cmc_separation": self.cmc_separation, "cmc_angle": self.cmc_angle,
                  "metacarpal": self.metacarpal,
                  "abd_across": self.mcp_abduction.across, "abd_along": self.mcp_abduction.along,
                  "mcp_across": self.mcp.across, "mcp_along": self.mcp.along,
                  "ip_across": self.ip.across, "ip_along": self.ip.along,
                  "proximal": self.proximal, "distal": self.distal,
                  "cmc_pronation_coupling": self.cmc_pronation_coupling}
        return tuple(float(values[name]) for name in THUMB_FIELDS)

    def cmc_axes(self):
        """The two CMC axes at rest: points and unit directions in the base frame.

        Returns
        -------
        (o1, a1, o2, a2) : tuple of ndarray (3,)
            The flexion axis through ``o1`` along ``a1``, the abduction axis
            through ``o2`` along ``a2`` (mm, unit vectors).
        """
        g = self.cmc_angle
        return (np.zeros(3), np.array([1.0, 0.0, 0.0]),
                np.array([0.0, 0.0, self.cmc_separation]), np.array([np.cos(g), np.sin(g), 0.0]))

    def frames(self, q):
        """Every frame of the thumb in its base frame, ``(..., 10, 4, 4)``.

        In the order of :data:`THUMB_FRAME_NAMES`; ``q (..., 5)`` rad.
        """
        return thumb_frames(self.record, as_finite_array(q, "q", last=(5,)))

    def cmc_pronation(self, q):
        """The first metacarpal's conjunct axial rotation, ``(...)`` rad, pronation positive.

        Two skew CMC axes turn the metacarpal about its own long axis as well, and the
        coupling adds ``cmc_pronation_coupling`` times CMC flexion (no degree of freedom
        of its own): the twist of the metacarpal's frame (``"cmc_abduction"``) about its
        +z in a swing-twist decomposition, ``2 atan2(R10 - R01, 1 + trace R)``, zero at
        rest (a turn about +z after the swing adds to it exactly). For this right thumb
        pronation (the pulp turning toward the fingers, as in opposition) is a negative
        turn about the distal +z.

        The coupling's sources: in opposition, CMC flexion and pronation go linearly
        together (markers on 15 subjects: Li and Tang 2007, Coordination of thumb
        joints during opposition, J Biomech 40(3):502-510); the metacarpal flexes,
        abducts and turns internally (pronates) together from radial abduction to
        opposition (CT of 9 volunteers: Kawanishi, Oka, Tanaka, Okada, Sugamoto and
        Murase, J Hand Surg Am); its primary rotations are coupled with internal and
        external rotation (CT of 44 subjects: Crisco, Patel, Halilaj and Moore 2015, J
        Biomech Eng 137(10):101002). None of their abstracts gives a coefficient. The
        default's magnitude is the ratio of the active ranges Chang and Pollard
        measured on their CMC models of 24 subjects, pronation-supination 23 deg
        against flexion-extension 76 deg (2008, IEEE Trans Biomed Eng 55(7):1897-1906):
        a ratio of two ranges, not a measured coupling, and it takes all of the
        pronation-supination as conjunct. Cheema et al. measured 26 deg of pronation
        from rest to opposition to the index (74 to 100 deg, CT of 10 hands, J Hand
        Surg Am 2006); :func:`condyle.hand.opposition.opposition` reports what the model
        gives (the anatomy page of the docs).

        >>> thumb = Thumb.default(metacarpal=46.0, proximal=36.0, distal=29.0)
        >>> float(thumb.cmc_pronation(np.zeros(5)))
        0.0
        """
        R = self.frames(q)[..., THUMB_FRAME_NAMES.index("cmc_abduction"), :3, :3]
        twist = 2.0 * np.arctan2(R[..., 1, 0] - R[..., 0, 1],
                                 1.0 + R[..., 0, 0] + R[..., 1, 1] + R[..., 2, 2])
        return -twist + 0.0

    def tip(self, q):
        """The thumb's tip ``(..., 3)`` mm in its base frame, for angles ``(..., 5)`` rad."""
        return self.frames(q)[..., -1, :3, 3]

    def __eq__(self, other):
        if not isinstance(other, Thumb):
            return NotImplemented
        return self.record == other.record and np.array_equal(self.limits, other.limits)

    def __hash__(self):
        return hash((self.record, self.limits.tobytes()))
