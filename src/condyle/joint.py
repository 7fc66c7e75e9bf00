"""One elliptic joint: the contact point, the frame angle and the transform.

A joint's ellipse is centred at the origin of its proximal frame and lies in
the joint's plane: x-z for abduction/adduction (Ad/Ab), y-z for
flexion/extension (F/E). It has a semi-axis ``along`` on z and a semi-axis
``across`` on x (Ad/Ab) or y (F/E). For the joint angle theta (the polar angle
of the contact point, measured from +z) the distal frame sits at the contact
point and is turned by phi, the direction of the ellipse's normal there, not by
theta: the distal bone turns and slides at once. On a circle
(``across == along``) phi equals theta exactly and the joint is an ordinary
revolute joint at the ellipse centre followed by a shift of the radius.

The paper's eqs. (1)-(4) write the contact point and phi with ``tan theta``;
they are the same as the forms used here on ``|theta| < 90`` degrees but
break at 90 degrees. The forms here hold for every theta (where the paper's
prose swaps labels, this module follows the one self-consistent reading the
authors' published numbers came from).

The joint's maths is written once, in :mod:`condyle.kernels.ellipse`; the
functions here are its numpy build (the compiled chain is made from the same
source), and :func:`ellipse_contact` adds phi itself, by an atan2 that is
smooth for every theta.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._validation import CondyleError, as_finite_array
from .geometry import check_length
from .kernels import ellipse as ellipse_kernel
from .kernels.backend import NUMPY

__all__ = [
    "ABDUCTION",
    "FLEXION",
    "EllipticJoint",
    "ellipse_contact",
    "ellipse_contact_derivative",
    "ellipse_contact_frame",
    "ellipse_contact_jet",
]

#: The plane of an abduction/adduction joint (x-z; rotation about +y).
ABDUCTION = "abduction"
#: The plane of a flexion/extension joint (y-z; rotation about -x).
FLEXION = "flexion"
_PLANES = (ABDUCTION, FLEXION)


#: Contact point and the frame angle's cosine and sine (no inverse trigonometry).
#:
#: ``ellipse_contact_frame(across, along, theta) -> (u, z, cos_phi, sin_phi)``: the
#: distal frame is turned by phi, the direction of the ellipse's normal, which is
#: ``(across^2 cos theta, along^2 sin theta)`` up to scale in the joint's (z, u)
#: coordinates; its cosine and sine come straight from that vector. Semi-axes in mm,
#: theta in rad, any broadcastable shapes. The numpy build of
#: :mod:`condyle.kernels.ellipse`, the source the compiled chain is made from.
#:
#: >>> u, z, c, s = ellipse_contact_frame(2.0, 1.0, np.pi / 4)
#: >>> round(float(s / c), 12)   # tan(phi) = (along / across)^2 tan(theta)
#: 0.25
_sincos, ellipse_contact_frame, ellipse_contact_jet, _ = NUMPY.get(ellipse_kernel.build)


def ellipse_contact(across, along, theta):
    """Contact point and frame angle of an elliptic joint (paper eqs. (1)-(4)).

    Parameters
    ----------
    across : float or ndarray
        Semi-axis across the bone (on x for Ad/Ab, on y for F/E), mm.
    along : float or ndarray
        Semi-axis along the bone (on z), mm.
    theta : float or ndarray, shape (...)
        Joint angle, the polar angle of the contact point from +z, rad.

    Returns
    -------
    u : ndarray, shape (...)
        Contact point's coordinate across the bone, mm.
    z : ndarray, shape (...)
        Contact point's coordinate along the bone, mm.
    phi : ndarray, shape (...)
        Frame angle, the direction of the ellipse's normal at the contact
        point, rad; continuous in theta and equal to theta on a circle.

    Examples
    --------
    >>> u, z, phi = ellipse_contact(5.0, 2.5, np.pi / 2)
    >>> float(u), round(float(z), 12), round(float(phi), 12)
    (5.0, 0.0, 1.570796326795)
    >>> u, z, phi = ellipse_contact(3.0, 3.0, 0.3)   # a circle: phi == theta
    >>> float(phi)
    0.3
    """
    s, c = _sincos(theta)
    u, z, _, _ = ellipse_contact_frame(across, along, theta)
    # phi - theta is the angle between the radius and the normal; the normal's
    # direction is (across^2 cos, along^2 sin) up to scale, so this difference
    # is an atan2 with a positive second argument: smooth for every theta and
    # exactly 0 on a circle.
    phi = theta + np.arctan2(
        (along * along - across * across) * s * c,
        across * across * c * c + along * along * s * s,
    )
    return u, z, phi


def ellipse_contact_derivative(across, along, theta):
    """Derivatives of :func:`ellipse_contact` with respect to theta.

    Parameters
    ----------
    across, along : float or ndarray
        Semi-axes, mm.
    theta : float or ndarray, shape (...)
        Joint angle, rad.

    Returns
    -------
    du, dz : ndarray, shape (...)
        Derivatives of the contact point's coordinates, mm/rad.
    dphi : ndarray, shape (...)
        Derivative of the frame angle, rad/rad.

    Examples
    --------
    >>> du, dz, dphi = ellipse_contact_derivative(3.0, 3.0, 0.0)
    >>> float(du), float(dz), float(dphi)
    (3.0, 0.0, 1.0)
    """
    return ellipse_contact_jet(across, along, theta)[4:]


def _in_plane(plane, u, z):
    """The point ``(u, z)`` of a joint's plane (x-z for abduction, y-z for flexion) in 3-D,
    ``(..., 3)``: a contact point, mm, or its derivative, mm/rad."""
    zero = np.zeros_like(u)
    if plane == ABDUCTION:
        return np.stack([u, zero, z], axis=-1)
    return np.stack([zero, u, z], axis=-1)


def _transform(plane, u, z, phi):
    """Homogeneous transforms ``(..., 4, 4)`` from the contact point and frame angle."""
    cp = np.cos(phi)
    sp = np.sin(phi)
    T = np.zeros((*np.shape(phi), 4, 4))
    T[..., 3, 3] = 1.0
    if plane == ABDUCTION:
        # rotation about +y by phi
        T[..., 0, 0] = cp
        T[..., 0, 2] = sp
        T[..., 1, 1] = 1.0
        T[..., 2, 0] = -sp
        T[..., 2, 2] = cp
        T[..., 0, 3] = u
    else:
        # rotation about x by -phi: flexion turns the bone toward the palm (+y)
        T[..., 0, 0] = 1.0
        T[..., 1, 1] = cp
        T[..., 1, 2] = sp
        T[..., 2, 1] = -sp
        T[..., 2, 2] = cp
        T[..., 1, 3] = u
    T[..., 2, 3] = z
    return T


@dataclass(frozen=True)
class EllipticJoint:
    """A joint whose distal bone rides on an ellipse on the proximal bone's head.

    Parameters
    ----------
    plane : {"abduction", "flexion"}
        ``"abduction"``: the ellipse lies in the x-z plane and the joint turns
        about +y; ``"flexion"``: the y-z plane, turning about -x so that
        positive angles flex toward the palm (+y).
    across : float
        Semi-axis across the bone (x for abduction, y for flexion), mm.
    along : float
        Semi-axis along the bone (z), mm.

    Examples
    --------
    >>> joint = EllipticJoint("flexion", across=5.0, along=2.5)
    >>> joint.contact_point(0.0)
    array([0. , 0. , 2.5])
    >>> joint.is_circle
    False
    >>> EllipticJoint.circle("flexion", 3.0).frame_angle(0.7)
    array(0.7)
    """

    plane: str
    across: float
    along: float

    def __post_init__(self):
        if self.plane not in _PLANES:
            raise CondyleError(
                f"Expected `plane` to be one of {_PLANES}, got {self.plane!r}."
            )
        object.__setattr__(self, "across", check_length(self.across, "across"))
        object.__setattr__(self, "along", check_length(self.along, "along"))

    @classmethod
    def circle(cls, plane, radius):
        """A circular joint: an ordinary revolute joint of the given radius (mm)."""
        return cls(plane, radius, radius)

    @property
    def is_circle(self):
        """True when the ellipse is a circle (the joint is revolute)."""
        return self.across == self.along

    def circular(self, radius=None):
        """The same joint made a circle, by default of radius ``along`` (mm)."""
        r = self.along if radius is None else radius
        return EllipticJoint(self.plane, r, r)

    def _parts(self, theta):
        theta = as_finite_array(theta, "theta")
        return theta, ellipse_contact(self.across, self.along, theta)

    def contact_point(self, theta):
        """Contact point in the proximal frame.

        Parameters
        ----------
        theta : array_like, shape (...)
            Joint angle, rad.

        Returns
        -------
        ndarray, shape (..., 3)
            The point, mm.
        """
        _, (u, z, _) = self._parts(theta)
        return _in_plane(self.plane, u, z)

    def frame_angle(self, theta):
        """Frame angle phi (the ellipse normal's direction), ``(...)`` rad."""
        _, (_, _, phi) = self._parts(theta)
        return np.asarray(phi)

    def transform(self, theta):
        """Homogeneous transform from the distal to the proximal frame.

        ``theta`` as in :meth:`contact_point`.

        Returns
        -------
        ndarray, shape (..., 4, 4)
            Rotation by phi about the joint's axis, translation to the contact
            point (paper eq. (5)).

        Examples
        --------
        >>> T = EllipticJoint.circle("abduction", 2.0).transform(np.pi / 2)
        >>> np.round(T, 12)
        array([[ 0.,  0.,  1.,  2.],
               [ 0.,  1.,  0.,  0.],
               [-1.,  0.,  0.,  0.],
               [ 0.,  0.,  0.,  1.]])
        """
        _, (u, z, phi) = self._parts(theta)
        return _transform(self.plane, u, z, phi)

    def derivatives(self, theta):
        """Analytic derivatives with respect to theta.

        ``theta`` as in :meth:`contact_point`.

        Returns
        -------
        dpoint : ndarray, shape (..., 3)
            Derivative of :meth:`contact_point`, mm/rad.
        dphi : ndarray, shape (...)
            Derivative of :meth:`frame_angle`, rad/rad.
        """
        theta = as_finite_array(theta, "theta")
        du, dz, dphi = ellipse_contact_derivative(self.across, self.along, theta)
        return _in_plane(self.plane, du, dz), np.asarray(dphi)
