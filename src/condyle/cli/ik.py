"""``condyle ik``: inverse kinematics from the command line."""

from __future__ import annotations

import sys

import numpy as np

from .._words import plural
from ..errors import CondyleError
from ..tables import check_output_size, read_table, write_table
from ._common import (
    add_finger_option,
    add_force_option,
    add_quiet_option,
    finger_input,
    load_finger,
    output_path,
    progress_of,
)
from ._outputs import add_input, add_output
from .finger import add_action, add_old_commands

POINT_COLUMNS = ("x", "y", "z")
ANGLE_COLUMNS = ("theta1", "theta2", "theta3", "theta4")
# Bytes per output row: 15 numbers of "%.10g" and commas.
_ROW_BYTES = 15 * 14

_HELP = """\
Joint angles that put the fingertip on target points (inverse kinematics).

Targets come from a CSV file with the header x,y,z (mm, frame 0: origin at
the MCP head's centre, +z along the metacarpal, +y toward the palm), or from
one of the paper's trajectories (--trajectory heart|circle|line|square).
Methods: newton (theta1 from the target, then Newton on the coupled flexion
chain; exact where reachable), pcl (nearest of a sampled point cloud;
--refine polishes it with Newton) and optimize (the paper's eq. (15) over the
whole path: smooth joint paths, soft PIP-DIP coupling of weight -r).

Output: a CSV with the targets, the angles theta1..theta4 (rad, or degrees
with --degrees: theta1_deg,...), the achieved fingertip tip_x,tip_y,tip_z, the
residual in mm and the flags converged (residual within --tol and angles
within the joint limits), within_limits and reachable (reachable at all, the
limits ignored; newton and refined pcl only), 1 or 0. It goes to -o FILE or,
without -o, to stdout. A summary goes to stderr. The exit status is 0 even if
some targets are not solved, unless --strict is given (then 1).
"""


def register(sub):
    add_old_commands(sub, __name__)


def add_ik(sub, name):
    """Add the ik command, named ``name``, to ``sub``; return its parser."""
    p = add_action(sub, name, "ik", _HELP)
    src = p.add_mutually_exclusive_group(required=True)
    add_input(src, "--targets", metavar="FILE", help="CSV of targets with the header x,y,z (mm)")
    src.add_argument("--trajectory", choices=("heart", "circle", "line", "square"),
                     help="one of the paper's trajectories (condyle.trajectories)")
    p.add_argument("--method", choices=("newton", "pcl", "optimize"), default="newton",
                   help="the IK method (default: newton)")
    add_finger_option(p)
    add_output(p, "-o", "--output", stdout=True, metavar="OUT", help="output CSV (default: stdout)")
    p.add_argument("--degrees", action="store_true", help="write the angles in degrees")
    p.add_argument("--tol", type=float, default=None, metavar="MM",
                   help="residual tolerance of 'converged', mm (default: 1e-6; optimize 1e-3)")
    p.add_argument("--alpha", type=float, default=None,
                   help="PIP-DIP coupling ratio theta3 = alpha * theta4 (default: the finger's)")
    p.add_argument("--ignore-limits", action="store_true",
                   help="newton: solve with the joint limits ignored (poses may lie outside)")
    g = p.add_argument_group("pcl")
    g.add_argument("-n", "--n-samples", type=int, default=8000, metavar="N",
                   help="size of the point cloud (default: 8000, the paper's)")
    add_input(g, "--cloud", metavar="FILE.npz",
              help="a saved point cloud (condyle.ik.PointCloud.save) instead of sampling")
    g.add_argument("--seed", type=int, default=0, help="seed of the sampled cloud (default: 0)")
    g.add_argument("--refine", action="store_true", help="polish each look-up with Newton")
    g = p.add_argument_group("optimize")
    g.add_argument("-r", type=float, default=None, metavar="R",
                   help="weight of the soft coupling term (default: 1; 0 relaxes it)")
    g.add_argument("--smooth", type=float, default=None,
                   help="weight of the joint-change term (default: 1, the paper's)")
    p.add_argument("--strict", action="store_true",
                   help="exit with status 1 unless every target converged")
    add_force_option(p)
    add_quiet_option(p)
    p.set_defaults(func=run_ik)
    return p


def _targets(args):
    if args.trajectory is not None:
        # lazy: `condyle --help` stays fast: a command loads this when it runs
        from ..trajectories import trajectory

        return trajectory(args.trajectory)
    aliases = {c: [f"{c}_mm"] for c in POINT_COLUMNS}
    values, _ = read_table(args.targets, POINT_COLUMNS, aliases=aliases,
                           progress=progress_of(args))
    return values


def _options(args):
    opts = {}
    if args.tol is not None:
        if not (np.isfinite(args.tol) and args.tol > 0):
            raise CondyleError(f"--tol {args.tol}: expected a positive number of mm.")
        opts["tol"] = args.tol
    if args.alpha is not None:
        if not (np.isfinite(args.alpha) and args.alpha > 0):
            raise CondyleError(f"--alpha {args.alpha}: expected a positive number.")
        opts["alpha"] = args.alpha
    for flag, value, method in (("--ignore-limits", args.ignore_limits, "newton"),
                                ("--refine", args.refine, "pcl"),
                                ("--cloud", args.cloud, "pcl"),
                                ("-r", args.r, "optimize"),
                                ("--smooth", args.smooth, "optimize")):
        if value not in (None, False) and args.method != method:
            raise CondyleError(f"{flag} applies only to --method {method}.")
    if args.method == "newton" and args.ignore_limits:
        opts["respect_limits"] = False
    if args.method == "pcl":
        if args.n_samples < 1:
            raise CondyleError(f"-n {args.n_samples}: expected a positive number of samples.")
        opts.update(n_samples=args.n_samples, seed=args.seed, refine=args.refine)
    if args.method == "optimize":
        for name in ("r", "smooth"):
            value = getattr(args, name)
            if value is not None:
                if not (np.isfinite(value) and value >= 0):
                    raise CondyleError(f"--{name} {value}: expected a number >= 0.")
                opts[name] = value
    return opts


#: Targets a Newton solve takes at a time when a progress bar counts them (each target is
#: solved on its own, so the chunks give the same angles as one call).
IK_CHUNK = 100_000


def _solve(finger, targets, method, opts, progress):
    """``ik.solve``; a large Newton batch in chunks, with a bar counting the targets."""
    import dataclasses

    # lazy: `condyle --help` stays fast: a command loads these when it runs
    from .. import ik
    from .._progress import progress_bar

    if method != "newton" or len(targets) <= IK_CHUNK:
        return ik.solve(finger, targets, method=method, **opts)
    parts = []
    with progress_bar(progress, len(targets), desc="ik newton", unit="target") as bar:
        for start in range(0, len(targets), IK_CHUNK):
            parts.append(ik.solve(finger, targets[start:start + IK_CHUNK], method=method,
                                  **opts))
            bar.update(len(parts[-1].residual))
    joined = {}
    for f in dataclasses.fields(parts[0]):
        first = getattr(parts[0], f.name)
        if isinstance(first, np.ndarray):
            joined[f.name] = np.concatenate([getattr(p, f.name) for p in parts])
        else:
            joined[f.name] = first  # method, tol, or None where the method does not say
    joined["message"] = ""  # recounted over every target
    return type(parts[0])(**joined)


def run_ik(args):
    from .. import ik  # lazy: `condyle --help` stays fast: a command loads this when it runs

    out = output_path(args.output, args.targets, args.cloud, finger_input(args.finger))
    finger = load_finger(args.finger)
    targets = _targets(args)
    opts = _options(args)
    check_output_size(len(targets) * _ROW_BYTES, out, force=args.force)
    if args.method == "pcl" and args.cloud is not None:
        cloud = ik.PointCloud.load(args.cloud)
        if args.alpha is not None:
            finger = finger.replace(alpha=args.alpha)
            del opts["alpha"]
        if not cloud.matches(finger):
            raise CondyleError(f"--cloud {args.cloud}: the cloud was sampled from another "
                               "finger (parameters, alpha or limits differ).")
        opts["cloud"] = cloud
    res = _solve(finger, targets, args.method, opts, progress_of(args))
    theta = np.degrees(res.theta) if args.degrees else res.theta
    suffix = "_deg" if args.degrees else ""
    columns = [*POINT_COLUMNS, *(f"{c}{suffix}" for c in ANGLE_COLUMNS),
               "tip_x", "tip_y", "tip_z", "residual_mm", "converged", "within_limits"]
    table = [targets, theta, res.tip, res.residual[:, None], res.converged[:, None],
             res.within_limits[:, None]]
    if res.reachable is not None:
        columns.append("reachable")
        table.append(res.reachable[:, None])
    comment = (f"condyle ik --method {args.method}: targets and tips in mm, angles in "
               f"{'degrees' if args.degrees else 'rad'}; {res.message}")
    write_table("-" if out is None else out, columns, np.hstack(table).astype(float),
                comment=comment, progress=progress_of(args))
    summary = res.summary()
    if out is not None:
        summary += f" Wrote {plural(len(targets), 'row')} to {out}."
    print(summary, file=sys.stderr)
    return 1 if args.strict and not res.success else 0
