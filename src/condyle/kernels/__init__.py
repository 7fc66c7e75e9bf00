"""The maths of motion, written once, compiled once.

* :mod:`~condyle.kernels.backend`: the numpy/numba mechanism, the compiled
  cache keyed on the sources' hash, chunks and workers;
* :mod:`~condyle.kernels.ahead`: loops compiled ahead by processes of their
  own while the caller goes on (the hand fit's);
* :mod:`~condyle.kernels.ellipse`: one elliptic joint, and a vectorisable sine,
  cosine and arctangent;
* :mod:`~condyle.kernels.chain`: the finger's chain (tip, landmarks, frames and
  their derivatives);
* :mod:`~condyle.kernels.status`: how a Levenberg-Marquardt solve ended, the one
  convention (``Status``) of both solvers;
* :mod:`~condyle.kernels.lm`: the one bounded Levenberg-Marquardt for many small
  problems (the IK's, the fits' per-frame solves), a status code per problem;
* :mod:`~condyle.kernels.lm_large`: the one Levenberg-Marquardt driver for a large
  problem (the hand fit's shared solve, the path IK, the finger fit's projected
  solve), its linear algebra passed in; a Jacobian check for either solver's
  residuals;
* :mod:`~condyle.kernels.roots`: the roots of eq. (10), theta1 from the target
  (one root, or all of them; a block of targets in lock-step);
* :mod:`~condyle.kernels.ik`: the inverse kinematics' per-target maths (starts,
  the fingertip's residual for the solver, the compiled first stage);
* :mod:`~condyle.kernels.finger_fit`: the whole-finger fit's frame angles,
  normal equations and projection.

The kernels know no :class:`~condyle.Finger`: they take a
:class:`~condyle.geometry.Geometry` record and arrays.
"""
