"""The speed of this tree against an earlier revision's, measured in one run on one machine.

Run: ``python benchmarks/compare.py [--base 5d75b35] [--rounds 5] [--workloads fk,ik,...]
[--cache DIR | --fresh]``.

The base revision's ``src/`` is extracted (``git archive``) beside its numba
cache, outside the repository, and removed again when the run ends, failed or
not. Every timing is a new process whose ``PYTHONPATH`` is one tree's ``src/``
(the process checks which ``condyle`` it imported), on that tree's own numba
cache (``NUMBA_CACHE_DIR``), one thread (BLAS and numba pinned, ``workers=1``
where the API takes it). First a warm-up process per tree, not counted, fills
the caches (the cold start is ``benchmarks/cold.py``'s); then ``--rounds``
rounds, each one process per tree, in alternating order (base first, then
current first), so that a change of the machine's load hits both. A process
runs every workload (its inputs made and its kernels loaded untimed, then the
best of a few runs, CPU time); the figure of a tree is the median over the
rounds, the ratio current / base with a bootstrap interval (and the ratio of
the shortest runs), and whether the current tree is within :data:`TOLERANCE`
of the base.

The workloads use only what both revisions have, on the same inputs (their
digests are compared): ``fk``, the paper's elliptic finger's ``Finger.fk``;
``ik``, ``condyle.ik.solve`` (the default method) on reachable targets;
``finger-fit``, ``fit_finger`` of the Leap Motion recording as
``benchmarks/fit_finger.py`` fits it; ``hand-fk``, ``Hand.fk``;
``hand-fit``, ``fit_hand`` of the hand recording's first frames as
``benchmarks/hand_fit.py`` calls it: the hand fit itself changed between the
default base and now (anatomical limits, skin-marker bounds, several starts),
so this ratio is also the cost of that change; ``hand-fit-one``, the same fit from the
base's one start (``starts`` the default hand's own length, where the tree has them: the
multi-start's work left out, the rest of the change in); ``hand-solve``, its like-for-like
part: the per-frame solve of every digit (``hand_fit.condyle_states``) of a
synthetic recording of the same anthropometric hand, from near each true pose
(each tree bounds it by its own joint limits, which contain the poses).

The compiled kernels are kept between runs in ``--cache`` (default
``condyle/compare`` in the user's cache folder), so only a first run compiles;
``--fresh`` uses a temporary folder instead.
"""

from __future__ import annotations

import os

for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(var, "1")

import argparse  # noqa: E402
import contextlib  # noqa: E402
import json  # noqa: E402
import shutil  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tarfile  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
DATA = REPO.parent / "shared" / "data"
#: The last commit before the work on issues 19-23 (2026-12-15).
DEFAULT_BASE = "5d75b35"
#: The current tree may be this much slower than the base (a fraction) and still keep its speed.
TOLERANCE = 0.05
#: The bootstrap's resamples, its interval's level and seed.
BOOTSTRAP = 2000
LEVEL = 0.95
SEED = 0
#: Workloads, in order, with the runs of each in one process (the shortest is kept).
WORKLOADS = {"fk": 7, "ik": 5, "finger-fit": 1, "hand-fk": 3, "hand-fit": 1, "hand-fit-one": 1,
             "hand-solve": 3}
#: Sizes: poses of ``fk``, targets of ``ik``, hands of ``hand-fk``, frames of the hand fit and
#: of the synthetic hand recording.
FK_POSES = 4_000_000
IK_TARGETS = 200_000
HAND_POSES = 1_000_000
HAND_FRAMES = 300
SOLVE_FRAMES = 2000
#: The synthetic recording's poses: each state's column uniform in this box (rad), inside both
#: revisions' joint limits of ``Hand.from_anthropometry(190, 85)``; its markers' noise (mm).
POSE_LOW = np.array([0.0] * 5 + [-0.2, 0.0, 0.0, 0.0] * 4)
POSE_HIGH = np.array([0.6, 0.6, 0.15, 0.8, 0.8] + [0.2, 1.2, 1.2, 1.2] * 4)
SOLVE_NOISE = 0.5
#: Every marker's place in its segment's frame (mm: dorsal and along the bone, as fitted ones
#: are), and the start's distance from the true pose, each angle uniform within this (rad): a
#: tracker's start from the last frame (from zero, two markers a digit leave local minima).
SOLVE_OFFSET = (0.0, -8.0, 10.0)
SOLVE_START = 0.15


# ---------------------------------------------------------------------- the statistics
def ratio_interval(base, current, *, level=LEVEL, resamples=BOOTSTRAP, seed=SEED):
    """Current over base: the ratio of the medians, its bootstrap interval, that of the minima.

    Parameters
    ----------
    base, current : array_like, shape (n,) and (m,)
        Each tree's times, s (one per round; n, m >= 1, every time > 0).
    level : float
        The interval's coverage (a percentile interval of the ratio of the resampled
        medians, each tree's rounds resampled on their own).

    Returns
    -------
    dict
        ``ratio``, ``low``, ``high`` and ``best`` (shortest over shortest), all current / base.
    """
    b, c = np.asarray(base, float), np.asarray(current, float)
    for name, t in (("base", b), ("current", c)):
        if t.ndim != 1 or t.size == 0 or not np.all(np.isfinite(t) & (t > 0)):
            raise ValueError(f"Expected `{name}` to be a non-empty 1-D array of positive "
                             f"times, got {t.tolist()!r}.")
    rng = np.random.default_rng(seed)
    boot = (np.median(rng.choice(c, (resamples, c.size)), axis=1)
            / np.median(rng.choice(b, (resamples, b.size)), axis=1))
    low, high = np.quantile(boot, [(1 - level) / 2, (1 + level) / 2])
    return {"ratio": float(np.median(c) / np.median(b)), "low": float(low), "high": float(high),
            "best": float(c.min() / b.min())}


def verdict(r, tolerance=TOLERANCE):
    """``"kept"``, ``"slower"`` or ``"unclear"``: the interval of :func:`ratio_interval` against
    ``1 + tolerance`` (wholly at or below it, wholly above, or across it)."""
    if r["high"] <= 1 + tolerance:
        return "kept"
    return "slower" if r["low"] > 1 + tolerance else "unclear"


# ---------------------------------------------------------------------- the child
def _digest(*arrays):
    import hashlib

    h = hashlib.sha1()
    for a in arrays:
        h.update(np.ascontiguousarray(a, dtype=float).tobytes())
    return h.hexdigest()[:12]


def _fk():
    import condyle

    finger = condyle.Finger.paper_elliptic()
    lim = finger.limits
    theta = np.random.default_rng(0).uniform(lim[:, 0], lim[:, 1], (FK_POSES, 4))
    return _digest(theta), lambda: float(finger.fk(theta, workers=1).sum())


def _ik():
    import condyle

    finger = condyle.Finger.paper_elliptic()
    targets = condyle.sample_workspace(finger, IK_TARGETS, seed=0, coupled=True).tips
    return _digest(targets), lambda: float(condyle.ik.solve(finger, targets, workers=1)
                                           .theta.sum())


def _finger_fit():
    from condyle.fit import finger as ff
    from fit_finger import recording

    lm, _ = recording()
    kw = {"registration": "per-frame-plane", "quiet": True, "max_nfev": 200}
    ff.fit_finger(lm[::8][:200], "elliptic", **kw)  # kernels loaded untimed
    return _digest(lm), lambda: float(ff.fit_finger(lm, "elliptic", **kw).rms)


def _hand():
    from condyle.hand import Hand

    return Hand.from_anthropometry(190.0, 85.0)


def _hand_fk():
    hand = _hand()
    q = np.random.default_rng(0).uniform(-0.2, 1.2, (HAND_POSES, 21))
    return _digest(q), lambda: float(hand.fk(q, workers=1).sum())


def _hand_fit():
    import condyle.io as cio
    from condyle.fit.hand import fit_hand

    rec = cio.read_recording(DATA / "hand" / "recording.tsv")
    fit_hand(rec, frames=slice(0, 20))  # kernels loaded untimed
    return _digest(rec.markers[:HAND_FRAMES]), lambda: float(
        fit_hand(rec, frames=slice(0, HAND_FRAMES)).rms)


def _hand_fit_one():
    import inspect

    import condyle.io as cio
    from condyle.fit.hand import fit_hand

    # One start, the base's: the default hand as it is (a tree with starts scales it to
    # each of them; its own length scales it by one).
    kw = {}
    if "starts" in inspect.signature(fit_hand).parameters:
        from condyle.fit.hand import hand_length

        kw["starts"] = (hand_length(_hand()),)
    rec = cio.read_recording(DATA / "hand" / "recording.tsv")
    fit_hand(rec, frames=slice(0, 20), **kw)  # kernels loaded untimed
    return _digest(rec.markers[:HAND_FRAMES]), lambda: float(
        fit_hand(rec, frames=slice(0, HAND_FRAMES), **kw).rms)


def _hand_solve():
    from types import SimpleNamespace

    from condyle.fit.hand import DIGIT_MARKERS
    from hand_fit import condyle_states

    hand = _hand()
    frames = list(DIGIT_MARKERS.values())
    offsets = np.tile(SOLVE_OFFSET, (len(frames), 1))
    rng = np.random.default_rng(0)
    q = rng.uniform(POSE_LOW, POSE_HIGH, (SOLVE_FRAMES, 21))
    points = hand.point_jacobian(q, list(zip(frames, offsets, strict=True)), jacobian=False)
    obs = points + rng.normal(0.0, SOLVE_NOISE, points.shape)
    valid = np.ones(obs.shape[:2], bool)
    fit = SimpleNamespace(hand=hand, frames=frames, offsets=offsets)
    q0 = q + rng.uniform(-SOLVE_START, SOLVE_START, q.shape)
    condyle_states(fit, obs[:2], valid[:2], q0[:2])  # kernels loaded untimed
    return _digest(obs), lambda: float(np.abs(condyle_states(fit, obs, valid, q0) - q).mean())


MAKERS = {"fk": _fk, "ik": _ik, "finger-fit": _finger_fit, "hand-fk": _hand_fk,
          "hand-fit": _hand_fit, "hand-fit-one": _hand_fit_one, "hand-solve": _hand_solve}


def child(names, expect):
    """Run the workloads here; print ``{name: {cpu, wall, inputs, check}}`` as JSON."""
    import condyle

    where = Path(condyle.__file__).resolve()
    if Path(expect).resolve() not in where.parents:
        raise SystemExit(f"compare.py: imported condyle from {where}, not from {expect}")
    out = {}
    for name in names:
        inputs, run = MAKERS[name]()
        best = None
        for _ in range(WORKLOADS[name]):
            c0, w0 = time.process_time(), time.perf_counter()
            check = run()
            cpu, wall = time.process_time() - c0, time.perf_counter() - w0
            if best is None or cpu < best[0]:
                best = (cpu, wall)
        out[name] = {"cpu": best[0], "wall": best[1], "inputs": inputs, "check": check}
    print(json.dumps(out))


# ---------------------------------------------------------------------- the parent
def git(*args, repo=REPO):
    return subprocess.run(["git", "-C", str(repo), *args], check=True, capture_output=True,
                          text=True).stdout.strip()


def resolve(rev, repo=REPO):
    """The full hash of the commit ``rev`` names, or ValueError in one line."""
    try:
        return git("rev-parse", "--verify", "--quiet", f"{rev}^{{commit}}", repo=repo)
    except subprocess.CalledProcessError:
        raise ValueError(f"Expected `--base` to name a commit of this repository, got "
                         f"{rev!r}.") from None


def extract(sha, folder, repo=REPO):
    """The revision's ``src/`` written under ``folder`` (``git archive``); that ``src``."""
    folder = Path(folder)
    shutil.rmtree(folder, ignore_errors=True)
    folder.mkdir(parents=True)
    proc = subprocess.Popen(["git", "-C", str(repo), "archive", sha, "src"],
                            stdout=subprocess.PIPE)
    with tarfile.open(fileobj=proc.stdout, mode="r|") as tar:
        tar.extractall(folder, filter="data")
    if proc.wait() != 0:
        raise RuntimeError(f"git archive {sha} failed")
    return folder / "src"


def run_child(src, cache, names):
    """One process on the tree ``src`` and the numba cache ``cache``: its figures."""
    env = {**os.environ, "PYTHONPATH": str(src), "NUMBA_CACHE_DIR": str(cache),
           "CONDYLE_COMPILE_NOTICE": "0"}
    out = subprocess.run([sys.executable, __file__, "--child", str(src), "--workloads",
                          ",".join(names)], env=env, capture_output=True, text=True)
    if out.returncode != 0:
        raise RuntimeError(f"compare.py: the child on {src.parent.name} failed:\n"
                           f"{out.stderr[-3000:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


@contextlib.contextmanager
def base_tree(sha, cache_root, fresh):
    """``(src, numba cache of the base, numba cache of the current tree)``; the base's source
    removed on leaving, its cache kept unless ``fresh`` (then everything is temporary)."""
    import fcntl

    root = Path(tempfile.mkdtemp(prefix="condyle-compare-")) if fresh else Path(cache_root)
    root.mkdir(parents=True, exist_ok=True)
    here = root / sha[:12]
    here.mkdir(exist_ok=True)
    with open(root / f"{sha[:12]}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # another run on the same base waits
        try:
            # Always the same folder for a revision: numba's cache is keyed on the path.
            yield extract(sha, here / "tree"), here / "numba", root / "current-numba"
        finally:
            shutil.rmtree(here / "tree", ignore_errors=True)
            if fresh:
                shutil.rmtree(root, ignore_errors=True)


def default_cache():
    home = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(home) / "condyle" / "compare"


def parse(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--base", default=DEFAULT_BASE, metavar="REV",
                        help=f"the revision to compare against (default {DEFAULT_BASE})")
    parser.add_argument("--rounds", type=int, default=5, help="processes per tree (>= 2)")
    parser.add_argument("--workloads", default=",".join(WORKLOADS),
                        help=f"comma-separated, of {', '.join(WORKLOADS)}")
    parser.add_argument("--cache", type=Path, default=default_cache(),
                        help="where the compiled kernels are kept between runs")
    parser.add_argument("--fresh", action="store_true",
                        help="compile into a temporary folder instead of --cache")
    parser.add_argument("--child", metavar="SRC", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    args.names = [n for n in args.workloads.split(",") if n]
    try:
        unknown = [n for n in args.names if n not in WORKLOADS]
        if unknown or not args.names:
            raise ValueError(f"Expected `--workloads` of {', '.join(WORKLOADS)}, got "
                             f"{args.workloads!r}.")
        if args.rounds < 2:
            raise ValueError(f"Expected `--rounds` of at least 2, got {args.rounds}.")
        if args.child is None:
            args.sha = resolve(args.base)
    except ValueError as exc:  # one line, as condyle's commands say bad input
        print(f"compare.py: error: {exc}", file=sys.stderr)
        raise SystemExit(2) from None
    return args


def measure(base_src, base_cache, cur_src, cur_cache, names, rounds, say=print):
    """The warm-up, then ``rounds`` alternating rounds: ``{tree: [child figures, ...]}``."""
    trees = {"base": (base_src, base_cache), "current": (cur_src, cur_cache)}
    for tree, (src, cache) in trees.items():
        t0 = time.perf_counter()
        run_child(src, cache, names)
        say(f"  warm-up, {tree}: {time.perf_counter() - t0:.0f} s (not counted; it compiles what "
            f"the cache lacks)")
    runs = {"base": [], "current": []}
    for r in range(rounds):
        order = ("base", "current") if r % 2 == 0 else ("current", "base")
        for tree in order:
            runs[tree].append(run_child(*trees[tree], names))
        say(f"  round {r + 1} of {rounds} ({' then '.join(order)}); load average "
            f"{os.getloadavg()[0]:.2f}")
    return runs


def report(runs, names):
    """Print the table, record the figures; the workloads outside the tolerance."""
    from _bench import record

    print(f"\n{'workload':12s}{'base s':>9s}{'current s':>11s}{'ratio':>8s}"
          f"{'95 % interval':>16s}{'best':>7s}  verdict (within {TOLERANCE:.0%}?)  inputs")
    outside = []
    for name in names:
        b = [run[name]["cpu"] for run in runs["base"]]
        c = [run[name]["cpu"] for run in runs["current"]]
        r = ratio_interval(b, c)
        v = verdict(r)
        same = len({run[name]["inputs"] for run in runs["base"] + runs["current"]}) == 1
        within = "yes" if r["ratio"] <= 1 + TOLERANCE else "NO"
        if within == "NO":
            outside.append(name)
        print(f"{name:12s}{np.median(b):9.3f}{np.median(c):11.3f}{r['ratio']:8.3f}"
              f"{r['low']:8.3f}-{r['high']:.3f}{r['best']:7.3f}  {within:3s} ({v})"
              f"{'':14s}{'same' if same else 'DIFFER'}")
        record(f"{name}, current / base", r["ratio"], "x base",
               f"{LEVEL:.0%} interval {r['low']:.3f}-{r['high']:.3f}, shortest over shortest "
               f"{r['best']:.3f}; medians {np.median(c):.3g} s (current) and "
               f"{np.median(b):.3g} s (base) CPU; {v}")
    checks = {n: (runs["base"][0][n]["check"], runs["current"][0][n]["check"]) for n in names}
    print("\nresults (base / current): " + "; ".join(f"{n} {b:.6g} / {c:.6g}"
                                                      for n, (b, c) in checks.items()))
    return outside


def main(argv=None):
    args = parse(argv)
    if args.child is not None:
        child(args.names, args.child)
        return
    subject = git("log", "-1", "--format=%h %cs", args.sha)
    head = git("log", "-1", "--format=%h %cs")
    dirty = " with uncommitted changes" if git("status", "--porcelain", "--", "src") else ""
    print(f"current tree {head}{dirty} against base {subject}; {args.rounds} rounds, CPU s, "
          f"one thread; load average {os.getloadavg()[0]:.2f}")
    with base_tree(args.sha, args.cache, args.fresh) as (base_src, base_cache, cur_cache):
        runs = measure(base_src, base_cache, REPO / "src", cur_cache, args.names, args.rounds)
    outside = report(runs, args.names)
    print(f"\nload average {os.getloadavg()[0]:.2f}; outside {TOLERANCE:.0%}: "
          f"{', '.join(outside) or 'none'}")


if __name__ == "__main__":
    main()
