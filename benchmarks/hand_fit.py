"""fit_hand on the real hand recording, and its per-frame solve against scipy's sparse solver.

Run: ``python benchmarks/hand_fit.py [--data ../shared/data] [--frames 6000] [--n 500]
[--cold]``.

* with ``--cold``, first the cold start: a fresh process with an empty numba
  cache (``NUMBA_CACHE_DIR`` a new temporary folder) fits the first
  ``--cold-frames`` frames twice; the first fit compiles the hand's kernels,
  the second runs them compiled: the CPU seconds of both, and their difference,
  the compiling; then the first ``condyle hand fit`` of :data:`FIRST_RUN_FRAMES`
  frames as a newcomer types it (a new process, imports included, an empty
  cache), against the issue's goal of :data:`FIRST_RUN_GOAL` s, and the same
  command again on the cache it filled (the warm run), wall and CPU seconds;

* the fit of the whole recording, elliptic and circular: marker rms on the
  fitted and the held-out frames, wall and CPU time (this process's; the
  machine may be shared), against the issue's goal of 30 s;
* the per-frame solve (each frame's 21 angles for the fitted hand, its
  markers in the hand frame, from zero): condyle's compiled per-digit
  Levenberg-Marquardt (``condyle.kernels.hand_markers.solve_digit``, on
  ``condyle.kernels.lm.make_solver``) against scipy's ``least_squares``
  (``trf``, the same analytic Jacobian as one block-diagonal sparse matrix,
  ``lsmr``) on the first ``--n`` frames, in the same run: time and final rms.
"""

from __future__ import annotations

import os

for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

import condyle.io as cio  # noqa: E402
from _bench import best_of, record  # noqa: E402
from condyle.fit.hand import fit_hand  # noqa: E402
from condyle.fit.hand_model import MarkerModel, digit_columns  # noqa: E402
from condyle.kernels.hand_markers import solve_digit  # noqa: E402

try:  # the kernels' records from the hand's tree (condyle.hand.tree, since 2026-12-24)
    from condyle.hand.tree import hand_records_of
except ImportError:  # an older tree: benchmarks/compare.py runs this file on its base too
    hand_records_of = None

GOAL_SECONDS = 30.0
#: Frames of the cold start's fits: enough for every kernel of the fit to run, few enough
#: that the fit itself is a small part of the first call.
COLD_FRAMES = 100
#: The first command's frames and its goal, wall s on an empty cache (issue 23).
FIRST_RUN_FRAMES = 1000
FIRST_RUN_GOAL = 20.0
#: Runs of condyle's per-frame solve, the fastest kept (one run is a few hundredths of a s).
SOLVE_REPEAT = 5


def cold_child(data, frames):
    """In this (fresh) process: the CPU seconds of two identical fits, as JSON on stdout."""
    c0 = time.process_time()
    rec = cio.read_recording(Path(data) / "hand" / "recording.tsv")
    times, rms = [], []
    for _ in range(2):
        t0 = time.process_time()
        fit = fit_hand(rec, frames=slice(0, frames))
        times.append(time.process_time() - t0)
        rms.append(fit.rms)
    print(json.dumps({"first": times[0], "second": times[1], "rms": rms,
                      "process": time.process_time() - c0}))


def cold_start(data, frames):
    """:func:`cold_child` in a new process with an empty numba cache; its figures (dict)."""
    with tempfile.TemporaryDirectory(prefix="condyle-cold-") as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        out = subprocess.run([sys.executable, __file__, "--data", data, "--cold-frames",
                              str(frames), "--cold-child"], env=env, check=True,
                             capture_output=True, text=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def print_cold(data, frames):
    c = cold_start(data, frames)
    record(f"first fit_hand of {frames} frames, empty numba cache", c["first"], "s CPU",
           f"{c['second']:.2f} s compiled")
    print(f"cold start (empty numba cache, a new process): first fit_hand of {frames} frames "
          f"CPU {c['first']:.1f} s, the same fit again {c['second']:.2f} s: compiling "
          f"{c['first'] - c['second']:.1f} s; the process {c['process']:.1f} s in all "
          f"(rms {c['rms'][0]:.6f} mm both times: {c['rms'][0] == c['rms'][1]})\n")


def first_run(data, frames):
    """``condyle hand fit`` of ``frames`` frames in new processes on one empty cache, twice:
    ``[(wall s, CPU s), ...]`` for the cold run and the warm one."""
    import resource

    out = []
    with (tempfile.TemporaryDirectory(prefix="condyle-cold-") as cache,
          tempfile.TemporaryDirectory(prefix="condyle-out-") as folder):
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        argv = [sys.executable, "-m", "condyle", "hand", "fit",
                str(Path(data) / "hand" / "recording.tsv"), "--frames", f"1:{frames}",
                "-o", str(Path(folder) / "fit.toml"), "--quiet"]
        for _ in range(2):
            before = resource.getrusage(resource.RUSAGE_CHILDREN)
            t0 = time.perf_counter()
            subprocess.run(argv, env=env, check=True, capture_output=True)
            wall = time.perf_counter() - t0
            after = resource.getrusage(resource.RUSAGE_CHILDREN)
            out.append((wall, (after.ru_utime - before.ru_utime)
                        + (after.ru_stime - before.ru_stime)))
    return out


def print_first_run(data, frames):
    (cold, cold_cpu), (warm, warm_cpu) = first_run(data, frames)
    record(f"first condyle hand fit of {frames} frames, empty numba cache", cold, "s wall",
           f"goal <= {FIRST_RUN_GOAL:.0f} s; {cold_cpu:.1f} s CPU; warm {warm:.1f} s wall, "
           f"{warm_cpu:.1f} s CPU")
    print(f"first condyle hand fit of {frames} frames (a new process, empty numba cache): "
          f"{cold:.1f} s wall, {cold_cpu:.1f} s CPU (goal <= {FIRST_RUN_GOAL:.0f} s wall: "
          f"{'met' if cold <= FIRST_RUN_GOAL else 'NOT met'}); warm (the cache it filled) "
          f"{warm:.1f} s wall, {warm_cpu:.1f} s CPU; load average {os.getloadavg()[0]:.1f} "
          f"(other load lengthens the wall time)\n")


def markers_system(fit, obs, valid):
    """Per-frame marker residuals and Jacobians in the hand frame (no coupling, no priors)."""
    spec = list(zip(fit.frames, fit.offsets, strict=True))

    def system(q):
        pts, J = fit.hand.point_jacobian(q, spec)
        r = np.where(valid[..., None], pts - np.nan_to_num(obs), 0.0).reshape(len(q), -1)
        return r, (J * valid[..., None, None]).reshape(len(q), r.shape[1], 21)

    return system


def condyle_states(fit, obs, valid, q0):
    """Each digit of each frame solved alone (markers only: no coupling, prior or limits)."""
    if hand_records_of is None:  # the records from the Hand itself, as the base had them
        from types import SimpleNamespace

        from condyle.fit.hand_model import digit_record

        hand = fit.hand
        model = MarkerModel(hand, fit.frames)
        rec = SimpleNamespace(records=[digit_record(hand, d) for d in range(5)],
                              origins=hand.origins, rotations=hand.rotations, limits=hand.limits)
    else:
        model = MarkerModel(fit.hand, fit.frames, hand_records_of)
        rec = hand_records_of(fit.hand)
    q = q0.copy()
    for d in range(5):
        idx = [m for m, dm in enumerate(model.digits) if dm == d]
        cols = digit_columns(d)
        local = (obs[:, idx] - rec.origins[d]) @ rec.rotations[d]
        q[:, cols], _, _ = solve_digit(
            rec.records[d], d == 0, [model.frame_index[m] for m in idx],
            fit.offsets[idx], local, valid[:, idx], q0[:, cols], q0[:, cols],
            limits=rec.limits[cols], penalised=np.zeros(21, bool)[cols],
            weights=(0.0, 0.0, 0.0))
    return q


def scipy_states(system, q0):
    from scipy.optimize import least_squares
    from scipy.sparse import block_diag

    n = q0.shape[0]
    sol = least_squares(lambda x: system(x.reshape(n, 21))[0].ravel(), q0.ravel(),
                        jac=lambda x: block_diag(list(system(x.reshape(n, 21))[1]),
                                                 format="csr"),
                        method="trf", tr_solver="lsmr", x_scale="jac", max_nfev=50)
    return sol.x.reshape(n, 21)


def rms(system, q):
    r = system(q)[0]
    return float(np.sqrt(np.mean(r**2) * 3))


#: Frames that stand in for a static trial in the timing of a static calibration.
STATIC_FRAMES = 100


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", default=str(Path(__file__).resolve().parents[2] / "shared"
                                              / "data"))
    parser.add_argument("--frames", type=int, default=6000)
    parser.add_argument("--n", type=int, default=500, help="frames of the solver comparison")
    parser.add_argument("--cold", action="store_true",
                        help="first time the cold start (kernels compiled, empty cache)")
    parser.add_argument("--cold-frames", type=int, default=COLD_FRAMES,
                        help="frames of the cold start's fits")
    parser.add_argument("--cold-child", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.cold_child:
        cold_child(args.data, args.cold_frames)
        return
    if args.cold:
        print_cold(args.data, args.cold_frames)
        print_first_run(args.data, FIRST_RUN_FRAMES)
    rec = cio.read_recording(Path(args.data) / "hand" / "recording.tsv")
    fits = {}
    for elliptic in (True, False):  # the compiled kernels loaded (or compiled) untimed
        fit_hand(rec, elliptic=elliptic, frames=slice(0, 300))
    for name, elliptic in (("elliptic", True), ("circular", False)):
        c0 = time.process_time()
        fit = fit_hand(rec, elliptic=elliptic, frames=slice(0, args.frames))
        cpu = time.process_time() - c0
        fits[name] = fit
        print(f"{name:9s} hand: rms {fit.rms:.3f} mm fitted, {fit.holdout_rms:.3f} mm held out; "
              f"wall {fit.seconds:.1f} s, CPU {cpu:.1f} s (goal <= {GOAL_SECONDS:.0f} s: "
              f"{'met' if cpu <= GOAL_SECONDS else 'NOT met'}); {fit.message}")
    # The same with a static calibration (its first 100 frames stand in for a static
    # trial: this times it, the recording has none) and the multi-start, as by default.
    c0 = time.process_time()
    fit = fit_hand(rec, frames=slice(0, args.frames), static=slice(0, STATIC_FRAMES))
    cpu = time.process_time() - c0
    print(f"elliptic, static calibration: rms {fit.rms:.3f} mm; CPU {cpu:.1f} s (goal <= "
          f"{GOAL_SECONDS:.0f} s: {'met' if cpu <= GOAL_SECONDS else 'NOT met'})")
    fit = fits["elliptic"]
    n = min(args.n, len(fit.q))
    obs = fit.recorded[:n]
    valid = np.isfinite(obs).all(axis=-1)
    system = markers_system(fit, obs, valid)
    q0 = np.zeros((n, 21))
    condyle_states(fit, obs[:2], valid[:2], q0[:2])  # compiled (or loaded) before timing
    t_lm, q_lm = best_of(lambda: condyle_states(fit, obs, valid, q0), SOLVE_REPEAT,
                         clock=time.process_time)
    t0 = time.process_time()
    q_sp = scipy_states(system, q0)
    t_sp = time.process_time() - t0
    print(f"\nper-frame solve of {n} frames from zero (CPU s, condyle's best of "
          f"{SOLVE_REPEAT}; final marker rms mm):")
    print(f"  condyle hand_markers    {t_lm:7.2f} s  rms {rms(system, q_lm):.3f}")
    print(f"  scipy trf sparse lsmr   {t_sp:7.2f} s  rms {rms(system, q_sp):.3f}  "
          f"({t_sp / t_lm:.1f}x condyle's time)")


if __name__ == "__main__":
    main()
