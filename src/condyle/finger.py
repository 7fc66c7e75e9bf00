"""The finger: three joints, four movements, forward kinematics and Jacobian.

The chain (paper eqs. (6)-(9))::

    T = J_abd(theta1) Tz(-c2) J_fe(theta2) Tz(L1) J_fe(theta3) Tz(L2) J_fe(theta4) Tz(L3)

Frame 0 sits at the centre of the MCP head, +z along the metacarpal (the
straight finger extends along +z), +y toward the palm (flexion is positive),
x = y cross z. Lengths in mm, angles in rad.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ._typing import ArrayLike
from ._validation import CondyleError, DataFileError, as_angles, as_finite_array, as_positive
from .geometry import FRAME_NAMES, JOINT_NAMES, LANDMARK_NAMES, PAPER_ORDER, PAPER_SYMBOLS, Geometry
from .joint import ABDUCTION, FLEXION, EllipticJoint
from .kernels import backend

__all__ = ["FRAME_NAMES", "JOINT_NAMES", "LANDMARK_NAMES", "PAPER_ELLIPTIC_PARAMETERS",
           "PAPER_LIMITS_DEG", "PAPER_PARAMETERS", "Finger", "in_limits"]

#: The paper's 12 parameters in its order (mm).
PARAMETER_NAMES = tuple(PAPER_SYMBOLS[name] for name in PAPER_ORDER)
#: The paper's simulation values (every joint a circle).
PAPER_PARAMETERS = (3.0, 3.0, 7.0, 7.0, 3.0, 3.0, 3.0, 3.0, 90.0, 35.0, 25.0, 20.0)
#: An elliptic set from the same work.
PAPER_ELLIPTIC_PARAMETERS = (5.0, 2.5, 10.0, 5.0, 2.5, 5.0, 5.0, 2.5, 90.0, 35.0, 25.0, 20.0)
#: Joint ranges of the paper's workspace, degrees: theta1..theta4.
PAPER_LIMITS_DEG = ((-50.0, 50.0), (0.0, 90.0), (0.0, 90.0), (0.0, 90.0))
#: The paper's PIP-DIP coupling ratio (theta3 = alpha * theta4).
PAPER_ALPHA = 7.0

_JOINT_FIELDS = ("abduction", "mcp", "pip", "dip")
_BONE_FIELDS = ("metacarpal", "proximal", "intermediate", "distal")
# The record's prefix of each joint's semi-axes.
_PREFIX = dict(zip(_JOINT_FIELDS, ("abd", "mcp", "pip", "dip"), strict=True))
# The chain module, imported on first use (the lazy import below says why).
_CHAIN = None


def _chain():
    global _CHAIN
    if _CHAIN is None:
        # lazy: `import condyle` stays light: kernels.chain loads numba's compiled kernels, scipy
        from .kernels import chain

        _CHAIN = chain
    return _CHAIN


@dataclass(frozen=True, eq=False)
class Finger:
    """A finger of three elliptic joints and four movements.

    Parameters
    ----------
    abduction : EllipticJoint
        MCP Ad/Ab (plane ``"abduction"``): semi-axes a1 (across, x), c1 (along, z).
    mcp : EllipticJoint
        MCP F/E (plane ``"flexion"``): b2 (across, y), c2 (along, z). The chain
        shifts back by c2 after Ad/Ab, to this ellipse's centre.
    pip : EllipticJoint
        PIP F/E: b4 (across), c4 (along).
    dip : EllipticJoint
        DIP F/E: b5 (across), c5 (along).
    metacarpal, proximal, intermediate, distal : float
        Bone lengths L0..L3, mm. L0 only draws the metacarpal (and places the
        metacarpal-base landmark at (0, 0, -L0)).
    alpha : float
        PIP-DIP coupling ratio for unloaded flexion, ``theta3 = alpha * theta4``.
    limits : array_like, shape (4, 2)
        Joint limits ``[min, max]`` per movement, rad. Default: the paper's
        ranges (theta1 in [-50, 50] degrees, the others in [0, 90] degrees).

    Examples
    --------
    >>> finger = Finger.paper()
    >>> finger.fk([0.0, 0.0, 0.0, 0.0])
    array([ 0.,  0., 89.])
    >>> np.round(finger.fk(np.radians([10, -10, 20, 30])), 10)
    array([14.3356234 , 12.35304054, 81.30136037])
    >>> finger.to_paper()
    array([ 3.,  3.,  7.,  7.,  3.,  3.,  3.,  3., 90., 35., 25., 20.])
    """

    abduction: EllipticJoint
    mcp: EllipticJoint
    pip: EllipticJoint
    dip: EllipticJoint
    metacarpal: float
    proximal: float
    intermediate: float
    distal: float
    alpha: float = PAPER_ALPHA
    limits: np.ndarray = dataclasses.field(
        default_factory=lambda: np.radians(np.array(PAPER_LIMITS_DEG))
    )

    def __post_init__(self) -> None:
        planes = (ABDUCTION, FLEXION, FLEXION, FLEXION)
        for field, plane in zip(_JOINT_FIELDS, planes, strict=True):
            joint = getattr(self, field)
            if not isinstance(joint, EllipticJoint):
                raise CondyleError(
                    f"Expected `{field}` to be an EllipticJoint, got {type(joint).__name__}."
                )
            if joint.plane != plane:
                raise CondyleError(
                    f"Expected `{field}` to be a {plane} joint, got plane {joint.plane!r}."
                )
        fields = {field: getattr(self, field) for field in _BONE_FIELDS}
        for field in _JOINT_FIELDS:
            joint = getattr(self, field)
            fields[f"{_PREFIX[field]}_across"] = joint.across
            fields[f"{_PREFIX[field]}_along"] = joint.along
        geometry = Geometry.checked(**fields)
        for field in _BONE_FIELDS:
            object.__setattr__(self, field, getattr(geometry, field))
        object.__setattr__(self, "alpha", as_positive(self.alpha, "alpha"))
        limits = as_finite_array(self.limits, "limits").copy()
        if limits.shape != (4, 2):
            raise CondyleError(f"Expected `limits` to have shape (4, 2), got {limits.shape}.")
        for k in range(4):
            if not limits[k, 0] < limits[k, 1]:
                raise CondyleError(
                    f"Expected `limits` of {JOINT_NAMES[k]} to be ordered (min < max), "
                    f"got [{limits[k, 0]!r}, {limits[k, 1]!r}] rad."
                )
        limits.setflags(write=False)
        object.__setattr__(self, "limits", limits)
        self._geometry: Geometry  # not a field: set here (the finger is frozen)
        object.__setattr__(self, "_geometry", geometry)

    @property
    def geometry(self) -> Geometry:
        """The semi-axes and bone lengths as a :class:`~condyle.geometry.Geometry` record (mm)."""
        return self._geometry

    @classmethod
    def from_geometry(cls, geometry: Geometry, alpha: float = PAPER_ALPHA,
                      limits: ArrayLike | None = None) -> Finger:
        """A finger from a :class:`~condyle.geometry.Geometry` record (mm)."""
        g = Geometry.checked(**dict(geometry._asdict()))
        kwargs: dict[str, Any] = {} if limits is None else {"limits": limits}
        return cls(
            abduction=EllipticJoint(ABDUCTION, g.abd_across, g.abd_along),
            mcp=EllipticJoint(FLEXION, g.mcp_across, g.mcp_along),
            pip=EllipticJoint(FLEXION, g.pip_across, g.pip_along),
            dip=EllipticJoint(FLEXION, g.dip_across, g.dip_along),
            metacarpal=g.metacarpal, proximal=g.proximal, intermediate=g.intermediate,
            distal=g.distal, alpha=alpha, **kwargs,
        )

    # ------------------------------------------------------------------ constructors
    @classmethod
    def from_paper(cls, parameters: ArrayLike, alpha: float = PAPER_ALPHA,
                   limits: ArrayLike | None = None) -> Finger:
        """Build a finger from the paper's 12-vector.

        Parameters
        ----------
        parameters : array_like, shape (12,)
            ``a1 c1 c2 b2 b4 c4 c5 b5 L0 L1 L2 L3``, mm (the paper's order;
            ``a`` is the semi-axis on x, ``b`` on y, ``c`` on z).
        alpha : float
            PIP-DIP coupling ratio.
        limits : array_like, shape (4, 2), optional
            Joint limits, rad; default the paper's.

        Examples
        --------
        >>> Finger.from_paper([5, 2.5, 10, 5, 2.5, 5, 5, 2.5, 90, 35, 25, 20]).pip
        EllipticJoint(plane='flexion', across=2.5, along=5.0)
        """
        return cls.from_geometry(Geometry.from_paper(parameters), alpha=alpha, limits=limits)

    @classmethod
    def paper(cls) -> Finger:
        """The paper's simulation finger: every joint a circle, alpha = 7."""
        return cls.from_paper(PAPER_PARAMETERS)

    @classmethod
    def paper_elliptic(cls) -> Finger:
        """The elliptic parameter set from the same work, alpha = 7."""
        return cls.from_paper(PAPER_ELLIPTIC_PARAMETERS)

    def to_paper(self) -> np.ndarray:
        """The paper's 12-vector ``a1 c1 c2 b2 b4 c4 c5 b5 L0 L1 L2 L3`` (mm), shape (12,)."""
        return self._geometry.to_paper()

    def replace(self, **changes: Any) -> Finger:
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    def circular(self) -> Finger:
        """The same finger with every joint made a circle of radius ``along``.

        The MCP F/E radius stays c2, so the chain's shift back to the MCP
        centre is unchanged.
        """
        return self.replace(**{f: getattr(self, f).circular() for f in _JOINT_FIELDS})

    @property
    def is_circular(self) -> bool:
        """True when every joint is a circle (an ordinary revolute chain)."""
        return all(getattr(self, f).is_circle for f in _JOINT_FIELDS)

    @property
    def length(self) -> float:
        """Length of the straight finger from the MCP centre to the tip, mm."""
        return float(self.fk(np.zeros(4))[2])

    def __eq__(self, other):
        if not isinstance(other, Finger):
            return NotImplemented
        return (
            np.array_equal(self.to_paper(), other.to_paper())
            and self.alpha == other.alpha
            and np.array_equal(self.limits, other.limits)
        )

    def __hash__(self):
        return hash((tuple(self.to_paper()), self.alpha, self.limits.tobytes()))

    def __repr__(self):
        p = ", ".join(f"{n}={v:g}" for n, v in zip(PARAMETER_NAMES, self.to_paper(), strict=True))
        return f"Finger({p}, alpha={self.alpha:g})"

    # ------------------------------------------------------------------ files
    @classmethod
    def from_file(cls, path: str | Path) -> Finger:
        """Read a finger from a TOML file (see :mod:`condyle.fingerfile`).

        Raises
        ------
        DataFileError
            What :func:`~condyle.fingerfile.finger_arguments` refuses, or a value the
            finger rejects (unordered limits).

        Examples
        --------
        >>> import tempfile, pathlib
        >>> path = pathlib.Path(tempfile.mkdtemp()) / "finger.toml"
        >>> _ = Finger.paper_elliptic().to_file(path)
        >>> Finger.from_file(path) == Finger.paper_elliptic()
        True
        """
        from . import fingerfile  # lazy: `import condyle` stays light: tomllib only for files

        arguments = fingerfile.finger_arguments(path)
        try:
            return Finger.from_geometry(**arguments)
        except CondyleError as exc:
            raise DataFileError(path, str(exc)) from None

    def to_file(self, path: str | Path) -> Path:
        """Write the finger to a readable TOML file; :meth:`from_file` reads it back exactly."""
        from . import fingerfile  # lazy: `import condyle` stays light: tomllib only for files

        fingerfile.write_finger(self, path)
        return Path(path)

    # ------------------------------------------------------------------ coupling and limits
    def couple(self, theta1: ArrayLike, theta2: ArrayLike, theta3: ArrayLike) -> np.ndarray:
        """Full angles from the independent ones under the PIP-DIP coupling.

        Parameters
        ----------
        theta1, theta2, theta3 : array_like, shape (...)
            MCP Ad/Ab, MCP F/E and PIP F/E angles, rad (broadcast together).

        Returns
        -------
        ndarray, shape (..., 4)
            ``(theta1, theta2, theta3, theta3 / alpha)``, rad.

        Examples
        --------
        >>> Finger.paper().couple(0.0, 0.5, 0.7)
        array([0. , 0.5, 0.7, 0.1])
        """
        t1, t2, t3 = np.broadcast_arrays(
            *(as_finite_array(t, n) for t, n in ((theta1, "theta1"), (theta2, "theta2"),
                                                 (theta3, "theta3")))
        )
        return np.stack([t1, t2, t3, t3 / self.alpha], axis=-1)

    @property
    def coupled_limits(self) -> np.ndarray:
        """Limits ``(3, 2)`` rad of (theta1, theta2, theta3) with theta4 = theta3 / alpha in range.

        Raises
        ------
        CondyleError
            If no coupled pose lies within the PIP and DIP limits.
        """
        lo3 = max(self.limits[2, 0], self.alpha * self.limits[3, 0])
        hi3 = min(self.limits[2, 1], self.alpha * self.limits[3, 1])
        if not lo3 <= hi3:
            raise CondyleError(
                f"No coupled pose with alpha={self.alpha:g} lies within the PIP and DIP limits."
            )
        return np.array([self.limits[0], self.limits[1], [lo3, hi3]])

    # ------------------------------------------------------------------ anatomy
    def to_anatomical(self, theta: ArrayLike, *, degrees: bool = False) -> np.ndarray:
        """The bone-to-bone angles ``(..., 4)`` of joint angles ``(..., 4)`` rad.

        Each joint's frame angle phi (flexion positive; the MCP abduction toward the
        finger frame's +x, since a finger alone does not know its side: a
        :class:`~condyle.hand.Hand` applies the anatomical sign). Exact; in degrees
        with ``degrees``.

        Examples
        --------
        >>> finger = Finger.paper_elliptic()
        >>> a = finger.to_anatomical(np.radians([10, 20, 30, 20]), degrees=True)
        >>> np.allclose(finger.from_anatomical(a, degrees=True), np.radians([10, 20, 30, 20]))
        True
        """
        # lazy: `import condyle` stays light: anatomy only when used
        from .anatomy import finger_map

        out = finger_map(self).to_anatomical(as_angles(theta))
        return np.degrees(out) if degrees else out

    def from_anatomical(self, angles: ArrayLike, *, degrees: bool = False) -> np.ndarray:
        """Joint angles ``(..., 4)`` rad from bone-to-bone angles ``(..., 4)`` (the inverse)."""
        # lazy: `import condyle` stays light: anatomy only when used
        from .anatomy import finger_map

        angles = as_angles(angles, "angles", degrees=bool(degrees))
        return finger_map(self).from_anatomical(np.radians(angles) if degrees else angles)

    @property
    def anatomical_limits(self) -> np.ndarray:
        """The joint limits as bone-to-bone angles, ``(4, 2)`` rad."""
        # lazy: `import condyle` stays light: anatomy only when used
        from .anatomy import finger_map

        return finger_map(self).limits_to_anatomical(self.limits)

    def within_limits(self, theta: ArrayLike, tol: float = 0.0) -> np.ndarray:
        """Whether angles ``(..., 4)`` rad lie within the joint limits (``tol`` rad of slack)."""
        return in_limits(as_angles(theta), self.limits, tol)

    def clip(self, theta: ArrayLike) -> np.ndarray:
        """Angles ``(..., 4)`` clipped into the joint limits, rad."""
        theta = as_angles(theta)
        return np.clip(theta, self.limits[:, 0], self.limits[:, 1])

    # ------------------------------------------------------------------ kinematics
    def fk(self, theta: ArrayLike, *, degrees: bool = False,
           workers: int | None = None) -> np.ndarray:
        """Fingertip position (paper eq. (9)).

        Parameters
        ----------
        theta : array_like, shape (..., 4)
            Joint angles theta1..theta4, rad (degrees with ``degrees=True``).
        workers : int, optional
            Threads sharing a large batch (more than 131072 poses); default
            every core this process may use.

        Returns
        -------
        ndarray, shape (..., 3)
            Fingertip in frame 0, mm.

        Examples
        --------
        >>> np.round(Finger.paper().fk([[0, 0, 0, 0], [10, -10, 20, 30]], degrees=True), 6)
        array([[ 0.      ,  0.      , 89.      ],
               [14.335623, 12.353041, 81.30136 ]])
        """
        theta = _checked_angles(theta, workers)
        if degrees:
            theta = np.radians(theta)
        return _chain().fingertip(self._geometry, theta, "auto", workers)

    def jacobian(self, theta: ArrayLike, *, return_tip: bool = False,
                 workers: int | None = None) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
        """Analytic fingertip Jacobian.

        Parameters
        ----------
        theta : array_like, shape (..., 4)
            Joint angles, rad.
        return_tip : bool
            Also return the fingertip ``(..., 3)`` mm, computed in the same pass.
        workers : int, optional
            Threads sharing a large batch; default every core.

        Returns
        -------
        ndarray, shape (..., 3, 4)
            ``d tip_i / d theta_j``, mm/rad.

        Examples
        --------
        >>> np.round(Finger.paper().jacobian(np.zeros(4)), 9) + 0.0
        array([[89.,  0.,  0.,  0.],
               [ 0., 93., 51., 23.],
               [ 0.,  0.,  0.,  0.]])
        """
        theta = _checked_angles(theta, workers)
        tip, jac = _chain().fingertip_and_jacobian(self._geometry, theta, workers=workers)
        return (jac, tip) if return_tip else jac

    def frames(self, theta: ArrayLike) -> np.ndarray:
        """Every frame of the chain at angles ``(..., 4)`` rad, as transforms to frame 0.

        Returns
        -------
        ndarray, shape (..., 9, 4, 4)
            One frame per entry of :data:`FRAME_NAMES` (frame 0 first, the
            fingertip last).
        """
        return _chain().frames(self._geometry, as_angles(theta))

    def landmarks(self, theta: ArrayLike) -> np.ndarray:
        """The points a motion-capture system reports at angles ``(..., 4)`` rad, in frame 0.

        Returns
        -------
        ndarray, shape (..., 5, 3)
            Metacarpal base (0, 0, -L0), MCP (the origin), PIP and DIP (the centres of
            their ellipses) and the fingertip, mm (:data:`LANDMARK_NAMES`).

        Examples
        --------
        >>> Finger.paper().landmarks(np.zeros(4))[:, 2]
        array([-90.,   0.,  38.,  66.,  89.])
        """
        theta = _checked_angles(theta)
        pts = _chain().landmarks(self._geometry, theta)
        out = np.zeros((*theta.shape[:-1], 5, 3))
        out[..., 0, 2] = -self.metacarpal
        out[..., 2:, :] = pts
        return out


#: Large angle arrays are checked this many poses at a time, so that the check's
#: temporaries stay small beside the output.
CHECK_CHUNK = 1 << 16


def in_limits(values: np.ndarray, limits: np.ndarray, tol: float = 0.0) -> np.ndarray:
    """Whether rows ``(..., n)`` lie in ``limits`` ``(n, 2)`` (``tol`` slack): ``(...)`` bool."""
    return np.all((values >= limits[:, 0] - tol) & (values <= limits[:, 1] + tol), axis=-1)


def _checked_angles(theta: object, workers: int | None = 1) -> np.ndarray:
    """``as_angles``, by chunks for a large float array (flat memory); the same messages.

    The chunks are checked on ``workers`` threads (None: every core; numpy's
    reductions release the GIL), so that a threaded call has no serial check.
    """
    if not (isinstance(theta, np.ndarray) and theta.size > 4 * CHECK_CHUNK
            and theta.dtype == np.float64 and theta.shape[-1:] == (4,)):
        return as_angles(theta)

    flat = theta.reshape(-1, 4)
    try:
        backend.run_chunks(lambda start, stop: as_angles(flat[start:stop]), flat.shape[0],
                           backend.resolve_workers(workers), chunk=CHECK_CHUNK)
    except CondyleError:
        return as_angles(theta)  # the message, indexed in the whole array
    return theta
