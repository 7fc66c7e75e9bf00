"""Forward kinematics throughput: condyle against a plain batched 4x4-matrix chain.

Run: ``python benchmarks/fk.py [--n 1000000] [--repeat 5] [--memory 10000000]``.
In the same run, on the same poses of the paper's finger and of its elliptic
set:

* one core (CPU time, best of ``--repeat``): condyle's compiled chain
  (``workers=1``), its numpy back end, and the baseline, a plain batched chain
  of 4x4 homogeneous matrices written here; poses/s, the ratio to the
  baseline, the largest difference (mm);
* both cores: ``workers=2`` against ``workers=1``, the best of ``2 * --repeat + 1``
  pairs of wall times (both run now), with the CPU-time accounting of
  :func:`_bench.paired_speedup` (``benchmarks/workers.py`` does the same for the IK);
* small calls: ``Finger.fk`` of 1 and of 100 poses (validation included), us;
* memory: the peak of ``Finger.fk`` on ``--memory`` poses (numpy's allocations,
  traced), against the output's size.
"""

from __future__ import annotations

import os

# One core for the baseline: keep BLAS from threading its matmuls.
for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(var, "1")

import argparse  # noqa: E402
import time  # noqa: E402
import tracemalloc  # noqa: E402

import numpy as np  # noqa: E402

import condyle  # noqa: E402
from _bench import best_of, paired_speedup, record, speedup_line  # noqa: E402
from condyle.kernels import backend, chain  # noqa: E402

#: The goals of the issue this benchmark answers.
GOAL_RATE = 30e6
GOAL_RATIO = 40.0
GOAL_ERROR = 1e-12
GOAL_WORKERS = 1.7
GOAL_ONE_US = 5.0
GOAL_HUNDRED_US = 10.0
GOAL_MEMORY = 0.10


def baseline_fk(g, theta):
    """A straightforward batched chain of 4x4 homogeneous matrices.

    Each joint: contact point r(theta) (sin, cos) on the ellipse, frame angle
    phi = atan2(u / across^2, z / along^2), a rotation by phi and the
    translation to the contact point; bone shifts as Tz matrices; the chain is
    multiplied with ``@`` over the batch.
    """
    n = theta.shape[0]

    def joint(across, along, t, plane):
        r = across * along / np.sqrt((along * np.sin(t)) ** 2 + (across * np.cos(t)) ** 2)
        u, z = r * np.sin(t), r * np.cos(t)
        phi = np.arctan2(u / across**2, z / along**2)
        c, s = np.cos(phi), np.sin(phi)
        T = np.zeros((n, 4, 4))
        T[:, 3, 3] = 1
        if plane == "xz":
            T[:, 0, 0], T[:, 0, 2], T[:, 1, 1], T[:, 2, 0], T[:, 2, 2] = c, s, 1, -s, c
            T[:, 0, 3] = u
        else:
            T[:, 0, 0], T[:, 1, 1], T[:, 1, 2], T[:, 2, 1], T[:, 2, 2] = 1, c, s, -s, c
            T[:, 1, 3] = u
        T[:, 2, 3] = z
        return T

    def tz(d):
        T = np.eye(4)
        T[2, 3] = d
        return T

    T = joint(g.abd_across, g.abd_along, theta[:, 0], "xz") @ tz(-g.mcp_along)
    T = T @ joint(g.mcp_across, g.mcp_along, theta[:, 1], "yz") @ tz(g.proximal)
    T = T @ joint(g.pip_across, g.pip_along, theta[:, 2], "yz") @ tz(g.intermediate)
    T = T @ joint(g.dip_across, g.dip_along, theta[:, 3], "yz") @ tz(g.distal)
    return T[:, :3, 3]


def per_call_us(func, calls):
    # CPU time per call (single-threaded), as the throughput rows; the caller keeps the best
    # of several.
    t0 = time.process_time()
    for _ in range(calls):
        func()
    return (time.process_time() - t0) / calls * 1e6


def throughput(name, finger, theta, repeat):
    g = finger.geometry
    rows = [
        ("condyle, one core", lambda: finger.fk(theta, workers=1)),
        ("condyle numpy back end", lambda: chain.fingertip(g, theta, backend="numpy")),
        ("baseline 4x4 matmul chain", lambda: baseline_fk(g, theta)),
    ]
    # CPU time of this single-threaded work: time spent waiting for a core on a shared
    # machine does not count against either side.
    results = {label: best_of(func, repeat, clock=time.process_time) for label, func in rows}
    base_time, base_tips = results["baseline 4x4 matmul chain"]
    n = theta.shape[0]
    print(f"\n{name}: {n:,} poses, best of {repeat}")
    print(f"{'method':28s} {'poses/s':>14s} {'vs baseline':>12s} {'max |diff| mm':>14s}")
    for label, (t, tips) in results.items():
        diff = float(np.max(np.abs(tips - base_tips)))
        print(f"{label:28s} {n / t:14,.0f} {base_time / t:11.1f}x {diff:14.2e}")
    t1 = results["condyle, one core"][0]
    diff = float(np.max(np.abs(results["condyle, one core"][1] - base_tips)))
    # Threads against one thread: wall time in pairs run now, with the CPU accounting that
    # tells the machine's other load from a shortfall of the code.
    s = paired_speedup(lambda: finger.fk(theta, workers=1), lambda: finger.fk(theta, workers=2),
                       2 * repeat + 1)
    print(f"{'condyle, workers=2 (wall)':28s} {n / s['wall2']:14,.0f}")
    print(speedup_line("  workers=2 against workers=1", s))
    return n / t1, base_time / t1, diff, s


def small_calls(finger, repeat):
    """``Finger.fk`` of one pose (an array and a list), of 100; the validation alone beside."""
    from condyle._validation import as_angles

    one = np.radians([10.0, -10.0, 20.0, 30.0])
    listed = one.tolist()
    hundred = np.tile(one, (100, 1))
    finger.fk(one)
    rows = {"1 pose": lambda: finger.fk(one), "1 pose as a list": lambda: finger.fk(listed),
            "100 poses": lambda: finger.fk(hundred),
            "check of 1 pose (as_angles)": lambda: as_angles(one),
            "check of 100 poses (as_angles)": lambda: as_angles(hundred)}
    times = {k: min(per_call_us(f, 20000) for _ in range(repeat)) for k, f in rows.items()}
    print(f"\nsmall calls (CPU time per call, best of {repeat} x 20000 calls):")
    for label, t in times.items():
        print(f"  Finger.fk of {label:32s} {t:6.2f} us" if "check" not in label
              else f"  {label:45s} {t:6.2f} us")
    return times["1 pose"], times["100 poses"]


def memory(finger, n):
    theta = np.random.default_rng(1).uniform(-1.0, 1.0, (n, 4))
    tracemalloc.start()
    tips = finger.fk(theta)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    extra = peak / tips.nbytes - 1.0
    print(f"\nmemory: Finger.fk of {n:,} poses: traced peak {peak / 2**20:,.1f} MiB, output "
          f"{tips.nbytes / 2**20:,.1f} MiB (+{100 * extra:.2f} %)")
    return extra


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=1_000_000, help="poses (default 1e6)")
    parser.add_argument("--repeat", type=int, default=5, help="best of R runs (default 5)")
    parser.add_argument("--memory", type=int, default=10_000_000,
                        help="poses of the memory run (default 1e7; 0 skips it)")
    args = parser.parse_args()

    print(f"forward kinematics (numba: {'yes' if backend.HAVE_NUMBA else 'no'}; "
          f"{backend.default_workers()} cores available)")
    goals = []
    for name, finger in (("paper", condyle.Finger.paper()),
                         ("paper_elliptic", condyle.Finger.paper_elliptic())):
        rng = np.random.default_rng(0)
        theta = rng.uniform(finger.limits[:, 0], finger.limits[:, 1], size=(args.n, 4))
        finger.fk(theta[:1000])  # compile (or load the cached kernel) outside the timing
        goals.append((name, *throughput(name, finger, theta, args.repeat)))
    t_one, t_hundred = small_calls(condyle.Finger.paper_elliptic(), args.repeat)
    extra = memory(condyle.Finger.paper_elliptic(), args.memory) if args.memory else None

    print("\ngoals")
    for name, rate, ratio, diff, par in goals:
        record(f"FK, {name}, one core", rate / 1e6, "M poses/s",
               f"{ratio:.0f}x the batched 4x4-matrix numpy chain; max difference {diff:.1e} mm")
        record(f"FK, {name}, workers=2", par["best"], "x workers=1",
               f"wall time, shortest of each; median pair {par['median']:.2f}x, CPU-time "
               f"bound {par['bound']:.2f}x")
        print(f"  {name}: {rate / 1e6:.1f} M poses/s (>= {GOAL_RATE / 1e6:.0f} M: "
              f"{'met' if rate >= GOAL_RATE else 'NOT met'}), {ratio:.0f}x baseline (>= "
              f"{GOAL_RATIO:.0f}x: {'met' if ratio >= GOAL_RATIO else 'NOT met'}), max error "
              f"{diff:.1e} mm ({'met' if diff <= GOAL_ERROR else 'NOT met'}), workers=2 "
              f"{par['best']:.2f}x wall ({'met' if par['best'] >= GOAL_WORKERS else 'NOT met'};"
              f" CPU-time bound {par['bound']:.2f}x: "
              f"{'met' if par['bound'] >= GOAL_WORKERS else 'NOT met'})")
    print(f"  small calls: 1 pose {t_one:.2f} us ({'met' if t_one <= GOAL_ONE_US else 'NOT met'}),"
          f" 100 poses {t_hundred:.2f} us "
          f"({'met' if t_hundred <= GOAL_HUNDRED_US else 'NOT met'})")
    record("FK of 1 pose", t_one, "us", "CPU time per call")
    record("FK of 100 poses", t_hundred, "us", "CPU time per call")
    if extra is not None:
        record("FK of 1e7 poses, peak memory", 100 * extra, "% over the output")
        print(f"  memory: output + {100 * extra:.2f} % "
              f"({'met' if extra <= GOAL_MEMORY else 'NOT met'})")


if __name__ == "__main__":
    main()
