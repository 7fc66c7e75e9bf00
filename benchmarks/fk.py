"""Forward kinematics throughput: condyle against a plain batched 4x4-matrix chain.

Run: ``python benchmarks/fk.py [--n 1000000] [--repeat 5]``. Both are timed in
the same run on the same poses of the paper's elliptic finger, on one core;
the script prints poses/s, the ratio, and the largest difference between the
two (mm).
"""

from __future__ import annotations

import os

# One core for both: keep BLAS from threading the baseline's matmuls.
for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(var, "1")

import argparse  # noqa: E402

import numpy as np  # noqa: E402

import condyle  # noqa: E402
from _bench import best_of  # noqa: E402
from condyle import _kernels  # noqa: E402


def baseline_fk(p, theta):
    """A straightforward batched chain of 4x4 homogeneous matrices (MODEL.md).

    Each joint: contact point r(theta) (sin, cos) on the ellipse, frame angle
    phi = atan2(u / across^2, z / along^2), a rotation by phi and the
    translation to the contact point; bone shifts as Tz matrices; the chain is
    multiplied with ``@`` over the batch.
    """
    a1, c1, c2, b2, b4, c4, c5, b5, _, L1, L2, L3 = p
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

    T = joint(a1, c1, theta[:, 0], "xz") @ tz(-c2)
    T = T @ joint(b2, c2, theta[:, 1], "yz") @ tz(L1)
    T = T @ joint(b4, c4, theta[:, 2], "yz") @ tz(L2)
    T = T @ joint(b5, c5, theta[:, 3], "yz") @ tz(L3)
    return T[:, :3, 3]


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=1_000_000, help="poses (default 1e6)")
    parser.add_argument("--repeat", type=int, default=5, help="best of R runs (default 5)")
    args = parser.parse_args()

    finger = condyle.Finger.paper_elliptic()
    p = finger.to_paper()
    rng = np.random.default_rng(0)
    theta = rng.uniform(finger.limits[:, 0], finger.limits[:, 1], size=(args.n, 4))
    finger.fk(theta[:1000])  # compile (or load the cached kernel) outside the timing

    rows = [
        ("condyle Finger.fk (auto)", lambda: finger.fk(theta)),
        ("condyle numpy back end", lambda: _kernels.fingertip(p, theta, backend="numpy")),
        ("baseline 4x4 matmul chain", lambda: baseline_fk(p, theta)),
    ]
    results = {name: best_of(func, args.repeat) for name, func in rows}
    base_time, base_tips = results["baseline 4x4 matmul chain"]
    print(f"forward kinematics, {args.n:,} poses of the elliptic paper finger, one core, "
          f"best of {args.repeat} (numba: {'yes' if _kernels.HAVE_NUMBA else 'no'})")
    print(f"{'method':28s} {'poses/s':>14s} {'vs baseline':>12s} {'max |diff| mm':>14s}")
    for name, (t, tips) in results.items():
        diff = float(np.max(np.abs(tips - base_tips)))
        print(f"{name:28s} {args.n / t:14,.0f} {base_time / t:11.1f}x {diff:14.2e}")


if __name__ == "__main__":
    main()
