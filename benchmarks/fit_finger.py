"""Whole-finger fits on the Leap Motion recording: condyle's solvers against plain scipy.

Run: ``python benchmarks/fit_finger.py [--stride 8] [--max-nfev 200]``. Uses
``../shared/data/Circle.txt`` (6073 frames) when the folder is there, else a
synthetic recording of the same size. The problem is the same for all three
(every frame's four angles plus the finger's shared parameters, the same
residuals, priors and registration; see :mod:`condyle.fit.finger`):

- baseline: ``scipy.optimize.least_squares`` over all unknowns at once with
  finite differences and the block sparsity pattern (``jac_sparsity``), trf
  and lsmr: the textbook formulation;
- condyle ``solver="sparse"``: the same joint problem with the analytic
  per-frame Jacobian blocks (dogbox, lsmr);
- condyle ``solver="projection"`` (the default): the angles eliminated frame
  by frame (variable projection), Levenberg-Marquardt on the shared
  parameters only (its 15 x 15 normal equations); on the whole recording also
  with MINPACK's lm as the outer solver (what it was before), for the ratio.

The two joint solvers run on every ``--stride``-th frame (they are slow); the
projection runs on that subset and on the whole recording. Printed: wall time,
residual evaluations, the fitted rms and held-out rms, and the largest
difference of the fitted paper parameters from the projection's.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares

from _bench import record
from condyle import Finger
from condyle.fit import finger as ff
from condyle.fit import finger_model as fm
from condyle.fit import finger_solvers as fs
from condyle.fit import frame_angles as fa

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "Circle.txt"


def recording():
    if DATA.is_file():
        return np.loadtxt(DATA).reshape(-1, 5, 3), "Circle.txt"
    rng = np.random.default_rng(0)
    truth = Finger.from_paper([7, 7, 7, 7, 3, 3, 3, 3, 68, 33, 19, 13], alpha=1.5)
    t3 = rng.uniform(0.1, 1.0, 6073)
    theta = np.column_stack([rng.uniform(-0.3, 0.3, 6073), rng.uniform(0, 1.0, 6073), t3,
                             t3 / 1.5])
    return truth.landmarks(theta) + rng.normal(0, 0.1, (6073, 5, 3)), "synthetic"


def baseline_fit(lm, max_nfev):
    """The plain formulation: least_squares with finite differences over jac_sparsity."""
    reg = ff.register_finger(lm, per_frame=True, plane="frame")
    held = ff.holdout_frames(len(lm))
    train = reg.valid & ~held
    data = reg.apply(lm)[train]
    start = Finger.paper_elliptic()
    dist = np.median(ff.landmark_distances(data), axis=0)
    g = start.geometry
    p0 = g._replace(metacarpal=dist[0], proximal=dist[1] - g.abd_along,
                    intermediate=dist[2] - g.pip_along, distal=dist[3] - g.dip_along)
    shared = fm.SharedParameters(p0, start.alpha, fm.SHARED["elliptic"] + fm.LENGTHS,
                                 fit_alpha=True, rigid=True, priors=fm.PRIORS["elliptic"],
                                 prior_weight=fm.PRIOR_WEIGHT)
    theta0, _ = fa.solve_angles(p0, start.alpha, data, fa.initial_angles(data[:, 2:5], p0))
    prob = fs.SparseFit(shared, data, ff.COUPLING_WEIGHT, None)
    x0 = np.concatenate([theta0.reshape(-1), shared.vector(p0, start.alpha)])
    sol = least_squares(prob.residuals, x0, jac_sparsity=prob.jac_sparsity(), method="trf",
                        tr_solver="lsmr", x_scale="jac", ftol=fs.FTOL, xtol=fs.XTOL,
                        gtol=fs.GTOL, max_nfev=max_nfev)
    theta, s = prob.split(sol.x)
    p, _, correction = shared.unpack(s)
    moved = fm.corrected(data, correction)
    err = np.linalg.norm(fm.model_landmarks(p, theta) - moved[:, 2:5], axis=-1)
    return p, float(np.sqrt(np.mean(err**2))), sol.nfev, sol.status > 0


def minpack_fit(lm, kw):
    """fit_finger with the projected outer problem solved by scipy's method="lm" (MINPACK)."""
    def solve(self, s0, *, loss, f_scale, max_nfev):
        return least_squares(self.residuals, s0, jac=self.jacobian, method="lm", x_scale="jac",
                             loss=loss, f_scale=f_scale, ftol=fs.FTOL, xtol=fs.XTOL,
                             gtol=fs.GTOL, max_nfev=max_nfev)

    own, fs.ProjectedFit.solve = fs.ProjectedFit.solve, solve
    try:
        return ff.fit_finger(lm, "elliptic", **kw)
    finally:
        fs.ProjectedFit.solve = own


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--stride", type=int, default=8, help="frames of the joint solvers' subset")
    ap.add_argument("--max-nfev", type=int, default=200)
    args = ap.parse_args()
    lm, name = recording()
    sub = lm[:: args.stride]
    print(f"{name}: {len(lm)} frames; subset every {args.stride}th: {len(sub)} frames")
    print(f"{'solver':<34}{'frames':>7}{'time s':>9}{'nfev':>6}{'rms mm':>9}{'held mm':>9}"
          f"{'max |dp| mm':>13}  converged")
    kw = {"registration": "per-frame-plane", "quiet": True, "max_nfev": args.max_nfev}
    ff.fit_finger(sub[:200], "elliptic", **kw)  # compile (or load the cached kernels) first
    t0 = time.perf_counter()
    ref = ff.fit_finger(sub, "elliptic", **kw)
    t_ref = time.perf_counter() - t0
    p_ref = ref.finger.to_paper()
    rows = [("condyle projection (default)", len(sub), t_ref, ref.nfev, ref.rms, ref.holdout_rms,
             0.0, ref.converged)]
    t0 = time.perf_counter()
    sp = ff.fit_finger(sub, "elliptic", solver="sparse", **kw)
    rows.append(("condyle sparse (analytic blocks)", len(sub), time.perf_counter() - t0, sp.nfev,
                 sp.rms, sp.holdout_rms, np.abs(sp.finger.to_paper() - p_ref).max(),
                 sp.converged))
    t0 = time.perf_counter()
    p, rms, nfev, ok = baseline_fit(sub, args.max_nfev)
    rows.append(("scipy trf + jac_sparsity (FD)", len(sub), time.perf_counter() - t0, nfev, rms,
                 float("nan"), np.abs(p - p_ref).max(), ok))
    t0 = time.perf_counter()
    full = ff.fit_finger(lm, "elliptic", **kw)
    rows.append(("condyle projection, all frames", len(lm), time.perf_counter() - t0, full.nfev,
                 full.rms, full.holdout_rms, 0.0, full.converged))
    # The same fit with the outer solve as it was before (MINPACK's lm on the tall Jacobian).
    t0 = time.perf_counter()
    old = minpack_fit(lm, kw)
    rows.append(("  same, outer MINPACK lm (before)", len(lm), time.perf_counter() - t0, old.nfev,
                 old.rms, old.holdout_rms, np.abs(old.finger.to_paper() - full.finger.to_paper()
                                                  ).max(), old.converged))
    record("fit_finger, all frames, elliptic", rows[3][2], "s",
           f"{rows[4][2] / rows[3][2]:.1f}x faster than its outer solve on MINPACK's lm; "
           f"{len(lm)} frames")
    for label, n, t, nfev, rms, held, dp, ok in rows:
        print(f"{label:<34}{n:>7}{t:>9.2f}{nfev:>6}{rms:>9.4f}{held:>9.4f}{dp:>13.4f}  {ok}")


if __name__ == "__main__":
    main()
