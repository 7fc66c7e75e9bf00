"""Inverse kinematics throughput and accuracy: condyle's methods beside two baselines.

Run: ``python benchmarks/ik.py [--n 100000] [--repeat 3] [--scipy-n 1000] [--rtb-n 5000]``.

Targets are the fingertips of ``--n`` random in-limit coupled poses of the
paper's finger (every joint a circle, so that roboticstoolbox-python can model
it exactly), plus the same for the paper's elliptic set. Every method runs in
the same process on one core:

* ``newton``: ``condyle.ik.solve`` (theta1 root, then the bounded coupled solve);
* ``pcl``: nearest of 8000 coupled samples (the paper's cloud size), without
  and with ``refine=True``; the cloud is built once, outside the timing;
* ``scipy loop``: one ``scipy.optimize.least_squares`` call per target on the
  coupled unknowns (theta1, theta2, theta3), with the analytic Jacobian and the
  limits as bounds, started from the middle of the limits; timed on a
  subsample (``--scipy-n``) and extrapolated;
* ``rtb ik_LM``: roboticstoolbox-python's compiled Levenberg-Marquardt
  (``Robot.ik_LM``, position only, joint limits on) on the same circular
  finger as an ETS chain, one call per target, on a subsample (``--rtb-n``)
  and extrapolated. It solves the four-angle chain without the PIP-DIP
  coupling, an easier, redundant problem. Install it with the ``bench``
  extra (``pip install roboticstoolbox-python``); without it the row says so.

Times are CPU seconds of this single-threaded process (best of ``--repeat``), except the
``workers=2`` rows: wall time on ten times the targets, in ``--pairs`` alternating pairs of
``workers=1`` and ``workers=2`` runs (the shortest of each), with the CPU-time bound that tells
the machine's other load from a shortfall of the code.
"solved" counts targets reached within 1e-6 mm by a pose within the joint
limits; "coupled" those whose pose also keeps theta3 = alpha * theta4 (1e-9 rad).
"""

from __future__ import annotations

import os

for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(var, "1")

import argparse  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402
from scipy.optimize import least_squares  # noqa: E402

import condyle  # noqa: E402
from _bench import best_of, paired_speedup, record, speedup_line  # noqa: E402
from condyle.ik import PointCloud  # noqa: E402

SOLVED = 1e-6  # mm
GOAL_RATE = 2.5e6  # targets/s, one core
COUPLED = 1e-9  # rad


def cpu_best_of(func, repeat):
    # CPU time of this (single-threaded) process, so that other load on the machine
    # does not count against either side; the best of `repeat` runs.
    return best_of(func, repeat, clock=time.process_time)


def stats(finger, theta, targets):
    residual = np.linalg.norm(finger.fk(theta) - targets, axis=-1)
    within = finger.within_limits(theta, tol=1e-12)
    solved = (residual <= SOLVED) & within
    coupled = solved & (np.abs(theta[:, 2] - finger.alpha * theta[:, 3]) <= COUPLED)
    return solved.mean(), coupled.mean(), residual.max(), np.median(residual)


def scipy_loop(finger, targets):
    """One bounded least-squares solve per target, coupled unknowns, analytic Jacobian."""
    box = finger.coupled_limits
    x0 = box.mean(axis=1)
    alpha = finger.alpha
    out = np.empty((len(targets), 4))

    def fun(x, f):
        return finger.fk(finger.couple(*x)) - f

    def jac(x, f):
        j = finger.jacobian(finger.couple(*x))
        return np.column_stack([j[:, 0], j[:, 1], j[:, 2] + j[:, 3] / alpha])

    for i, f in enumerate(targets):
        sol = least_squares(fun, x0, jac=jac, bounds=(box[:, 0], box[:, 1]), args=(f,),
                            xtol=1e-15, ftol=1e-15, gtol=1e-15, max_nfev=100)
        out[i] = finger.couple(*sol.x)
    return out


def rtb_robot(finger):
    """The circular finger as a roboticstoolbox ETS chain, or an error message."""
    try:
        import roboticstoolbox as rtb
        from roboticstoolbox import ET
    except Exception as exc:  # ImportError, or a broken install
        return None, f"roboticstoolbox-python not importable ({type(exc).__name__}: {exc})"
    if not finger.is_circular:
        return None, "not a circular finger"
    g = finger.geometry
    c1, c2, c4, c5 = g.abd_along, g.mcp_along, g.pip_along, g.dip_along
    L1, L2, L3 = g.proximal, g.intermediate, g.distal
    # Ad/Ab about +y, the F/E joints about -x, each followed by its radius and bone.
    ets = (ET.Ry() * ET.tz(c1 - c2) * ET.Rx(flip=True) * ET.tz(c2 + L1)
           * ET.Rx(flip=True) * ET.tz(c4 + L2) * ET.Rx(flip=True) * ET.tz(c5 + L3))
    robot = rtb.Robot(ets)
    robot.qlim = np.array(finger.limits).T
    check = np.radians([10.0, 20.0, 30.0, 5.0])
    if not np.allclose(robot.fkine(check).t, finger.fk(check), atol=1e-9):
        return None, "the ETS chain does not reproduce condyle's FK"
    return robot, ""


def rtb_loop(robot, targets):
    mask = np.array([1.0, 1.0, 1.0, 0.0, 0.0, 0.0])
    T = np.eye(4)
    out = np.empty((len(targets), 4))
    for i, f in enumerate(targets):
        T[:3, 3] = f
        out[i] = robot.ik_LM(T, mask=mask, joint_limits=True, tol=1e-12).q
    return out


def memory(finger, n, seed):
    """The traced peak of ``solve`` on ``n`` targets (numpy's allocations), GiB."""
    import tracemalloc

    box = finger.coupled_limits
    x = np.random.default_rng(seed).uniform(box[:, 0], box[:, 1], (n, 3))
    targets = finger.fk(finger.couple(*x.T))
    del x
    tracemalloc.start()
    res = condyle.ik.solve(finger, targets)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    print(f"memory: newton on {n:,} targets: traced peak {peak / 2**30:.2f} GiB beside the "
          f"targets' {targets.nbytes / 2**30:.2f} GiB ({res.n_converged:,} converged)\n")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=100_000, help="targets (default 100000)")
    parser.add_argument("--repeat", type=int, default=3, help="best of this many runs")
    parser.add_argument("--scipy-n", type=int, default=1000, help="scipy loop subsample")
    parser.add_argument("--rtb-n", type=int, default=5000, help="ik_LM subsample")
    parser.add_argument("--pairs", type=int, default=5,
                        help="workers=1 / workers=2 pairs of the threaded rows")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--memory", type=int, default=0,
                        help="also trace the peak memory of newton on this many targets")
    args = parser.parse_args()
    if args.memory:
        memory(condyle.Finger.paper(), args.memory, args.seed)

    rows = []
    goals = []
    speedups = []

    def row(name, finger, n_timed, seconds, theta, targets, note=""):
        rate = n_timed / seconds
        solved, coupled, worst, median = stats(finger, theta, targets)
        rows.append((name, rate, solved, coupled, worst, median, note))
        return rate

    for label, finger in (("paper", condyle.Finger.paper()),
                          ("paper_elliptic", condyle.Finger.paper_elliptic())):
        ws = condyle.sample_workspace(finger, args.n, seed=args.seed, coupled=True)
        targets = ws.tips
        condyle.ik.solve(finger, targets[:100])  # compile outside the timing
        t, res = cpu_best_of(lambda f=finger, x=targets: condyle.ik.solve(f, x, workers=1),
                             args.repeat)
        rate_newton = row(f"newton [{label}]", finger, len(targets), t, res.theta, targets)
        goals.append((label, rate_newton))
        # Both cores, wall time (the big batches are chunked over threads), in alternating
        # pairs so that a change of the machine's load hits both sides.
        big = np.tile(targets, (10, 1))
        par = paired_speedup(lambda f=finger, x=big: condyle.ik.solve(f, x, workers=1),
                             lambda f=finger, x=big: condyle.ik.solve(f, x, workers=2),
                             args.pairs)
        res2 = condyle.ik.solve(finger, big, workers=2)
        row(f"newton [{label}] workers=2", finger, len(big), par["wall2"], res2.theta, big,
            f"{len(big):,} targets, wall time, {par['best']:.2f}x workers=1")
        speedups.append(speedup_line(f"newton [{label}] workers=2 against workers=1", par))
        record(f"IK newton, {label}, workers=2", par["best"], "x workers=1",
               f"wall time, shortest of each; median pair {par['median']:.2f}x, CPU-time "
               f"bound {par['bound']:.2f}x")
        if label != "paper":
            continue
        cloud = PointCloud.build(finger, 8000, seed=args.seed + 1)  # not the targets
        t, res = cpu_best_of(lambda f=finger, x=targets, c=cloud:
                             condyle.ik.solve(f, x, method="pcl", cloud=c), args.repeat)
        row("pcl 8000", finger, len(targets), t, res.theta, targets)
        t, res = cpu_best_of(lambda f=finger, x=targets, c=cloud:
                             condyle.ik.solve(f, x, method="pcl", cloud=c, refine=True),
                             args.repeat)
        row("pcl 8000 + refine", finger, len(targets), t, res.theta, targets)
        sub = targets[: args.scipy_n]
        t, theta = cpu_best_of(lambda f=finger, x=sub: scipy_loop(f, x), 1)
        rate_scipy = row("scipy least_squares loop", finger, len(sub), t, theta, sub,
                         f"{len(sub)} targets, extrapolated")
        robot, why = rtb_robot(finger)
        rate_rtb = None
        if robot is None:
            rows.append(("rtb ik_LM", None, None, None, None, None, why))
        else:
            sub = targets[: args.rtb_n]
            rtb_loop(robot, sub[:10])
            t, theta = cpu_best_of(lambda r=robot, x=sub: rtb_loop(r, x), 1)
            rate_rtb = row("rtb ik_LM (uncoupled)", finger, len(sub), t, theta, sub,
                           f"{len(sub)} targets, extrapolated")
        paper_rates = (rate_newton, rate_scipy, rate_rtb)

    print(f"IK of {args.n} reachable targets (random in-limit coupled poses), one core\n")
    print(f"{'method':<28}{'targets/s':>12}{'solved':>9}{'coupled':>9}{'worst mm':>11}"
          f"{'median mm':>11}  note")
    for name, rate, solved, coupled, worst, median, note in rows:
        if rate is None:
            print(f"{name:<28}{'-':>12}{'-':>9}{'-':>9}{'-':>11}{'-':>11}  {note}")
            continue
        print(f"{name:<28}{rate:>12,.0f}{solved:>9.2%}{coupled:>9.2%}{worst:>11.2e}"
              f"{median:>11.2e}  {note}")
    print()
    for line in speedups:
        print(line)
    rate_newton, rate_scipy, rate_rtb = paper_rates
    print(f"\nnewton / scipy loop: {rate_newton / rate_scipy:,.0f}x")
    if rate_rtb is not None:
        print(f"newton / rtb ik_LM:  {rate_newton / rate_rtb:,.0f}x")
    against = f"{rate_newton / rate_rtb:,.0f}x rtb ik_LM" if rate_rtb else "rtb not installed"
    for label, rate in goals:
        worst = next(r[4] for r in rows if r[0] == f"newton [{label}]")
        notes = [against] if label == "paper" else []
        record(f"IK newton, {label}, one core", rate / 1e6, "M targets/s",
               "; ".join([*notes, f"worst error {worst:.1e} mm"]))
    for label, rate in goals:
        print(f"goal newton >= {GOAL_RATE:,.0f} targets/s one core [{label}]: "
              f"{'met' if rate >= GOAL_RATE else 'NOT met'} ({rate:,.0f})")


if __name__ == "__main__":
    main()
