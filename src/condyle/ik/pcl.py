"""Point-cloud IK: the nearest workspace sample (the paper's "PCL", Algorithm 3).

The paper samples about 8000 random poses within the limits (Algorithm 1),
keeps their fingertips, and answers a target with the pose of the nearest
fingertip, by brute force. Here the cloud comes from
:func:`condyle.workspace.sample_workspace` (coupled by default, so that every
answer obeys theta3 = alpha * theta4), is indexed with scipy's
:class:`~scipy.spatial.cKDTree`, and can be saved and loaded. With
``refine=True`` each look-up is the start of the Newton step of
:mod:`condyle.ik.newton` (theta1 free, the limits respected), and a target
that start does not solve gets the full Newton solve, so a refined look-up is
as exact and as honest as ``method="newton"``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .._validation import (
    CondyleError,
    DataFileError,
    as_angles,
    as_finite_array,
    as_points,
    as_positive,
)
from ..kernels import ik as kern
from ..kernels.status import Status
from ..tables import atomic_write
from ..tree.finger import finger_records_of
from ..workspace import PAPER_N_SAMPLES, Workspace, sample_workspace
from . import engine
from ._result import IKResult
from .arguments import as_theta0, check_targets, resolve_finger
from .seeds import start_tables

if TYPE_CHECKING:
    from .._typing import ArrayLike
    from ..finger import Finger

__all__ = ["DEFAULT_SEED", "PointCloud", "solve_pcl"]

#: The default random seed of a cloud built on the fly, so that look-ups are repeatable.
DEFAULT_SEED = 0
_FORMAT = "condyle-pointcloud-1"


@dataclass(frozen=True, eq=False)
class PointCloud:
    """A workspace sample indexed for nearest-fingertip look-ups.

    Parameters
    ----------
    workspace : Workspace
        Angles ``(n, 4)`` rad and fingertips ``(n, 3)`` mm.
    parameters : array_like, shape (12,)
        The finger's paper 12-vector (mm) the cloud was sampled from.
    alpha : float
        The finger's coupling ratio.
    limits : array_like, shape (4, 2)
        The finger's joint limits, rad.

    Examples
    --------
    >>> import condyle
    >>> cloud = PointCloud.build(condyle.Finger.paper(), 2000, seed=1)
    >>> len(cloud), cloud.coupled
    (2000, True)
    >>> theta, dist, index = cloud.query([[0.0, 60.0, 50.0]])
    >>> theta.shape, bool(dist[0] < 5.0)
    ((1, 4), True)
    """

    workspace: Workspace
    parameters: np.ndarray
    alpha: float
    limits: np.ndarray

    def __post_init__(self) -> None:
        if not isinstance(self.workspace, Workspace):
            raise CondyleError(
                f"Expected `workspace` to be a Workspace, got {type(self.workspace).__name__}."
            )
        if len(self.workspace) == 0:
            raise CondyleError("Expected a point cloud with at least one sample.")
        object.__setattr__(self, "parameters", np.asarray(self.parameters, dtype=float).copy())
        object.__setattr__(self, "limits", np.asarray(self.limits, dtype=float).copy())
        object.__setattr__(self, "alpha", float(self.alpha))
        from scipy.spatial import cKDTree  # here: importing it costs 0.2 s

        self._tree: Any  # not a field: set here (the cloud is frozen)
        object.__setattr__(self, "_tree", cKDTree(self.workspace.tips))

    @classmethod
    def build(cls, finger: Finger, n_samples: int = PAPER_N_SAMPLES, *,
              seed: int | np.random.Generator | None = DEFAULT_SEED, coupled: bool = True,
              method: str = "random") -> PointCloud:
        """Sample the finger's workspace and index it.

        Parameters
        ----------
        finger : Finger
            The finger (its limits bound the samples; its alpha couples them).
        n_samples : int
            Cloud size (the paper's: 8000).
        seed : int or numpy.random.Generator, optional
            Random seed (default :data:`DEFAULT_SEED`; None for a fresh one).
        coupled : bool
            Sample coupled poses (theta3 = alpha * theta4), as the solver
            needs; False samples all four angles independently, as the
            paper's Algorithm 1 did.
        method : {"random", "grid"}
            Passed to :func:`~condyle.workspace.sample_workspace`.
        """
        ws = sample_workspace(finger, n_samples, seed=seed, coupled=coupled, method=method)
        return cls(ws, finger.to_paper(), finger.alpha, finger.limits)

    def __len__(self):
        return len(self.workspace)

    @property
    def theta(self) -> np.ndarray:
        """Sample angles ``(n, 4)`` rad."""
        return self.workspace.theta

    @property
    def tips(self) -> np.ndarray:
        """Sample fingertips ``(n, 3)`` mm."""
        return self.workspace.tips

    @property
    def coupled(self) -> bool:
        """Whether the samples obey theta3 = alpha * theta4."""
        return self.workspace.coupled

    def matches(self, finger: Finger) -> bool:
        """True when the cloud was sampled from this finger (parameters, alpha, limits)."""
        return (np.array_equal(self.parameters, finger.to_paper())
                and self.alpha == finger.alpha
                and np.array_equal(self.limits, finger.limits))

    def query(self, targets: ArrayLike, *,
              workers: int | None = 1) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The nearest sample of each target.

        Parameters
        ----------
        targets : array_like, shape (..., 3)
            Fingertip targets, mm.
        workers : int
            Threads for the KD-tree query (-1: all cores).

        Returns
        -------
        theta : ndarray, shape (..., 4)
            The nearest samples' angles, rad.
        distance : ndarray, shape (...)
            Distance to the nearest sample's fingertip, mm.
        index : ndarray of int, shape (...)
            The samples' indices.
        """
        targets = check_targets(targets)
        dist, idx = self._tree.query(targets.reshape(-1, 3), k=1, workers=workers)
        batch = targets.shape[:-1]
        return (self.theta[idx].reshape(*batch, 4), dist.reshape(batch),
                idx.reshape(batch))

    # ------------------------------------------------------------------ files
    def save(self, path: str | Path) -> Path:
        """Save to ``.npz`` (exact), with the finger it was sampled from.

        Examples
        --------
        >>> import tempfile, pathlib, condyle
        >>> cloud = PointCloud.build(condyle.Finger.paper(), 100, seed=2)
        >>> path = cloud.save(pathlib.Path(tempfile.mkdtemp()) / "cloud.npz")
        >>> back = PointCloud.load(path)
        >>> np.array_equal(back.tips, cloud.tips), back.matches(condyle.Finger.paper())
        (True, True)
        """
        path = Path(path)
        if path.suffix != ".npz":
            raise CondyleError(f"{path}: expected a .npz file name for a point cloud.")
        with atomic_write(path, "wb") as fh:
            np.savez(fh, format=_FORMAT, theta=self.theta, tips=self.tips,
                     coupled=self.coupled, parameters=self.parameters, alpha=self.alpha,
                     limits=self.limits)
        return path

    @classmethod
    def load(cls, path: str | Path) -> PointCloud:
        """Load a cloud saved by :meth:`save`.

        Raises
        ------
        DataFileError
            Naming the file, on anything but a whole cloud file: not a zip
            archive, truncated, a damaged member (the archive's CRC), a
            missing or misshapen array, non-finite numbers.

        Examples
        --------
        >>> import tempfile, pathlib
        >>> bad = pathlib.Path(tempfile.mkdtemp()) / "cloud.npz"
        >>> _ = bad.write_bytes(b"PK\x03\x04 not really")
        >>> PointCloud.load(bad)  # doctest: +ELLIPSIS
        Traceback (most recent call last):
        ...
        condyle.errors.DataFileError: ...cloud.npz: not a condyle point-cloud file (...)
        """
        path = Path(path)
        if not path.is_file():
            raise CondyleError(f"{path}: no such file.")
        try:
            with np.load(path, allow_pickle=False) as npz:
                if not hasattr(npz, "files"):
                    raise ValueError("a single array, not an archive of named arrays")
                if "format" not in npz.files or str(npz["format"]) != _FORMAT:
                    raise DataFileError(path, "not a condyle point-cloud file "
                                        "(save one with PointCloud.save)")
                arrays = {k: npz[k] for k in ("theta", "tips", "coupled", "parameters",
                                              "alpha", "limits")}
            return cls._from_arrays(arrays)
        except DataFileError:
            raise
        except Exception as exc:
            # On damaged bytes numpy's and zipfile's readers raise a dozen kinds of error
            # (BadZipFile, EOFError, zlib.error, RuntimeError for a flipped encryption bit,
            # tokenize errors from an array header, ...): each one means a damaged file.
            reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            raise DataFileError(path, f"not a condyle point-cloud file ({reason})") from None

    @classmethod
    def _from_arrays(cls, a):
        """A cloud from the arrays of a file, every one checked."""
        theta = as_angles(a["theta"], "theta")
        tips = as_points(a["tips"], "tips")
        if theta.ndim != 2 or tips.shape != (len(theta), 3):
            raise ValueError(f"theta {theta.shape} and tips {tips.shape} do not pair up")
        parameters = as_finite_array(a["parameters"], "parameters", last=(12,))
        limits = as_finite_array(a["limits"], "limits", last=(4, 2))
        if parameters.ndim != 1 or limits.ndim != 2 or a["coupled"].shape != ():
            raise ValueError("misshapen parameters, limits or coupled")
        alpha = as_positive(float(as_finite_array(a["alpha"], "alpha")), "alpha")
        ws = Workspace(theta, tips, bool(a["coupled"]))
        return cls(ws, parameters, alpha, limits)


def solve_pcl(finger: Finger, targets: ArrayLike, *, n_samples: int = PAPER_N_SAMPLES,
              cloud: PointCloud | None = None, refine: bool = False,
              theta0: ArrayLike | None = None,
              seed: int | np.random.Generator | None = DEFAULT_SEED, coupled: bool = True,
              alpha: float | None = None, limits: ArrayLike | None = None,
              tol: float = engine.DEFAULT_TOL, backend: str = "auto",
              workers: int | None = 1) -> IKResult:
    """Inverse kinematics by nearest workspace sample (paper Algorithm 3).

    Parameters
    ----------
    finger : Finger
        The finger.
    targets : array_like, shape (..., 3)
        Fingertip targets, mm (finite).
    n_samples : int
        Size of the cloud built when ``cloud`` is not given (the paper's 8000).
    cloud : PointCloud, optional
        A prebuilt cloud of this finger (same parameters, alpha and limits).
    refine : bool
        Polish each look-up with the Newton step (and the full Newton solve
        where that start fails): exact where reachable.
    theta0 : array_like, shape (..., 4), optional
        Known poses, rad, broadcastable to the targets' batch shape; only
        with ``refine=True``. Of the refined look-up and the solutions of
        ``solve_newton(..., theta0=theta0)`` that converge, the one nearest
        ``theta0`` (Euclidean norm over the four angles) is returned.
    seed : int, optional
        Seed of the cloud built on the fly.
    coupled : bool
        Build a coupled cloud (default); an uncoupled one answers with poses
        that break theta3 = alpha * theta4 (refining restores the coupling).
    alpha, limits : optional
        Override the finger's coupling and limits (the cloud is then built
        for the overridden finger).
    tol : float
        Residual tolerance of ``converged``, mm.
    backend : {"auto", "numba", "numpy"}
        For the refinement.
    workers : int
        Threads for the KD-tree query.

    Returns
    -------
    IKResult
        ``reachable`` is None for plain look-ups (not checked) and the Newton
        solver's verdict with ``refine=True``; ``iterations`` counts the
        refinement's steps.

    Examples
    --------
    >>> import condyle
    >>> finger = condyle.Finger.paper()
    >>> targets = condyle.trajectories.heart()
    >>> res = solve_pcl(finger, targets, n_samples=8000)
    >>> bool(res.residual.max() < 5.0), res.n_converged   # look-ups are never exact
    (True, 0)
    >>> res = solve_pcl(finger, targets, n_samples=8000, refine=True)
    >>> res.success, bool(res.residual.max() < 1e-9)
    (True, True)
    """
    # The kernels' record from the tree of the caller's finger (checked first): an override
    # of alpha or the limits leaves the geometry, and that finger's record is the one kept.
    finger, geom = resolve_finger(finger, alpha, limits), finger_records_of(finger)
    targets = check_targets(targets)
    tol = as_positive(tol, "tol")
    batch = targets.shape[:-1]
    if theta0 is not None:
        if not refine:
            raise CondyleError("`theta0` needs refine=True with method='pcl' (a plain "
                               "look-up returns the nearest sample, whatever the guess).")
        theta0 = as_theta0(theta0, batch).reshape(-1, 4)
    if cloud is None:
        cloud = PointCloud.build(finger, n_samples, seed=seed, coupled=coupled)
    elif not isinstance(cloud, PointCloud):
        raise CondyleError(f"Expected `cloud` to be a PointCloud, got {type(cloud).__name__}.")
    elif not cloud.matches(finger):
        raise CondyleError("The point cloud was built for another finger (its parameters, "
                           "alpha or limits differ); build one with PointCloud.build(finger).")
    theta, _, _ = cloud.query(targets, workers=workers)
    if not refine:  # a look-up, no solve: a target not reached is not done (MAX_ITER)
        return IKResult.build(finger, theta, targets, limits=finger.limits, method="pcl",
                              tol=tol, iterations=np.zeros(batch, dtype=np.int64),
                              ended=Status.MAX_ITER, geometry=geom)
    use_numba = engine.use_numba(backend)
    flat = np.ascontiguousarray(targets.reshape(-1, 3))
    start = np.ascontiguousarray(theta.reshape(-1, 4)[:, :3])
    box = finger.coupled_limits
    th3, err, iters = kern.solve_lm(geom, finger.alpha, flat, start, box, use_numba)
    reachable = np.ones(flat.shape[0], dtype=bool)

    def solve_roots(sub, guess=None):
        """The root-finding method's solve of ``sub`` (as ``solve_newton``'s, every core)."""
        return engine.solve_roots(geom, finger.alpha, sub, box, start_tables(geom, finger.alpha),
                                  tol, engine.use_numba(backend, sub.shape[0]), None,
                                  theta0=guess, limits=finger.limits)

    if theta0 is not None:
        # Every target: the refined look-up and the Newton candidates, nearest theta0.
        full, full_err, full_iters, reachable, _ = solve_roots(flat, theta0)
        cand = np.stack([th3, full[:, :3]], axis=1)
        pick = engine.pick_nearest(cand, np.stack([err, full_err], axis=1), theta0,
                                    finger.alpha, finger.limits, tol)
        th3 = cand[np.arange(flat.shape[0]), pick]
        iters += full_iters
        todo = np.zeros(0, dtype=np.intp)
    else:
        todo = np.nonzero(err > tol)[0]
    if todo.size:
        full, full_err, full_iters, full_reachable, _ = solve_roots(flat[todo])
        better = full_err < err[todo]
        th3[todo[better]] = full[better, :3]
        iters[todo] += full_iters
        reachable[todo] = full_reachable
    out = np.concatenate([th3, th3[:, 2:3] / finger.alpha], axis=1)
    return IKResult.build(finger, out.reshape(*batch, 4), targets, limits=finger.limits,
                          method="pcl", tol=tol, iterations=iters.reshape(batch),
                          reachable=reachable.reshape(batch), geometry=geom)
