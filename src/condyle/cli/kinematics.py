"""``condyle finger fk`` and ``condyle finger workspace``: forward kinematics from the command line.

The old top-level ``condyle fk`` and ``condyle workspace`` are the same commands
(:func:`condyle.cli.finger.add_old_command`).
"""

from __future__ import annotations

import os
import sys

import numpy as np

from .._words import plural
from ..errors import CondyleError
from ..tables import check_output_size, read_table, write_table
from ..workspace import WORKSPACE_COLUMNS, sample_workspace
from ._common import (
    add_finger_option,
    add_force_option,
    add_quiet_option,
    angle_warning,
    finger_input,
    load_finger,
    output_path,
    parse_floats,
    progress_of,
    say,
)
from ._outputs import add_input, add_output, add_value
from .finger import add_action, add_old_commands

ANGLE_COLUMNS = ("theta1", "theta2", "theta3", "theta4")

_FK_HELP = """\
Fingertip positions (mm, frame 0: origin at the MCP head's centre, +z along
the metacarpal, +y toward the palm) for joint angles theta1..theta4 (MCP Ad/Ab,
MCP, PIP and DIP flexion).

Angles come from a CSV file with the header theta1,theta2,theta3,theta4 (in
radians, or in degrees with --degrees; a header theta1_deg,... is read as
degrees by itself), or from --theta on the command line. Output: a CSV with the
angles (in the input's unit) and x,y,z in mm, to -o FILE or, without -o, a
table on stdout. Angles outside the finger's limits get a one-line warning on
stderr (it says when they look like degrees given without --degrees); the
result is written all the same.
"""

_WS_HELP = """\
Sample the fingertip workspace (the paper's Algorithm 1): joint angles drawn
uniformly within the finger's limits (or on a grid with --grid), optionally
with the PIP-DIP coupling theta3 = alpha * theta4, mapped to fingertips.
Writes a CSV (columns theta1_rad..theta4_rad, x_mm, y_mm, z_mm) or an NPZ,
chosen by the -o file's extension; without -o, the CSV goes to stdout.
"""


def _finger_and_output(parser, func, output_help):
    """The options ``fk`` and ``workspace`` end with, ``-o`` described by ``output_help``."""
    add_finger_option(parser)
    add_output(parser, "-o", "--output", stdout=True, metavar="OUT", help=output_help)
    add_force_option(parser)
    add_quiet_option(parser)
    parser.set_defaults(func=func)


def register(sub):
    add_old_commands(sub, __name__)


def add_fk(sub, name):
    """Add the fk command, named ``name``, to ``sub``; return its parser."""
    p = add_action(sub, name, "fk", _FK_HELP)
    src = p.add_mutually_exclusive_group(required=True)
    add_input(src, "--angles", metavar="FILE",
              help="CSV of angles with the header theta1,theta2,theta3,theta4")
    add_value(src, "--theta", metavar="T1,T2,T3,T4",
              help="one pose on the command line, e.g. --theta 10,-10,20,30 --degrees")
    p.add_argument("--degrees", action="store_true", help="angles are in degrees (default: rad)")
    _finger_and_output(p, run_fk, "output CSV (default: table on stdout)")
    return p


def add_workspace(sub, name):
    """Add the workspace command, named ``name``, to ``sub``; return its parser."""
    w = add_action(sub, name, "workspace", _WS_HELP)
    w.add_argument("-n", type=int, default=8000, metavar="N",
                   help="number of samples (default: 8000, the paper's)")
    w.add_argument("--seed", type=int, default=None, help="random seed")
    w.add_argument("--coupled", action="store_true",
                   help="impose theta3 = alpha * theta4 (the finger's alpha)")
    w.add_argument("--grid", action="store_true",
                   help="a regular grid of floor(N^(1/d)) values per free angle instead of random")
    _finger_and_output(w, run_workspace, "output .csv or .npz (default: CSV on stdout)")
    return w


def _read_angles(args):
    if args.theta is not None:
        return parse_floats(args.theta, 4, "--theta")[None, :], args.degrees
    aliases = {c: [f"{c}_deg", f"{c}_rad"] for c in ANGLE_COLUMNS}
    values, found = read_table(args.angles, ANGLE_COLUMNS, aliases=aliases)
    units = {f.rpartition("_")[2] for f in found if f.endswith(("_deg", "_rad"))}
    if len(units) > 1:
        raise CondyleError(f"{args.angles}: the angle columns mix degrees and radians.")
    if "rad" in units and args.degrees:
        raise CondyleError(f"{args.angles}: --degrees given but the columns say rad.")
    return values, args.degrees or "deg" in units


def run_fk(args):
    out = output_path(args.output, args.angles, finger_input(args.finger))
    finger = load_finger(args.finger)
    theta, degrees = _read_angles(args)
    check_output_size(len(theta) * _FK_ROW_BYTES, out, force=args.force)
    tips = finger.fk(theta, degrees=degrees)  # validates the angles: an error comes first
    source = f"--theta {args.theta}" if args.theta is not None else str(args.angles)
    note = angle_warning(theta, finger.limits, degrees=degrees, source=source)
    if note:
        say(args, f"warning: {note}")
    suffix = "_deg" if degrees else ""
    columns = [f"{c}{suffix}" for c in ANGLE_COLUMNS] + ["x", "y", "z"]
    table = np.hstack([theta, tips])
    if out is None:
        print("  ".join(f"{c:>12}" for c in columns))
        for row in table:
            print("  ".join(f"{v:12.6f}" for v in row))
        return 0
    write_table(out, columns, table,
                comment=f"condyle fk: angles in {'degrees' if degrees else 'rad'}, x y z in mm",
                progress=progress_of(args))
    print(f"wrote {plural(len(table), 'fingertip')} to {out}", file=sys.stderr)
    return 0


# Bytes per sample written: 7 float64 in an .npz; 7 numbers of "%.17g" and commas in a CSV.
_NPZ_BYTES = 7 * 8
_CSV_BYTES = 7 * 24
# Bytes per fk row: 7 numbers of "%.10g" (or the table's 12 characters) and separators.
_FK_ROW_BYTES = 7 * 14


# Bytes of memory per workspace sample: angles and tips, with the sampler's temporaries.
_SAMPLE_BYTES = 400


def run_workspace(args):
    out = output_path(args.output, finger_input(args.finger))
    if args.n < 1:
        raise CondyleError(f"-n {args.n}: expected a positive number of samples.")
    if args.seed is not None and args.seed < 0:
        raise CondyleError(f"--seed {args.seed}: expected a non-negative integer.")
    npz = out is not None and out.suffix == ".npz"
    check_output_size(args.n * (_NPZ_BYTES if npz else _CSV_BYTES), out, force=args.force)
    try:
        memory = os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (AttributeError, ValueError, OSError):  # pragma: no cover - Windows
        memory = float("inf")
    if args.n * _SAMPLE_BYTES > memory / 2:  # --force or not: the samples are held at once
        raise CondyleError(f"-n {args.n}: about {args.n * _SAMPLE_BYTES / 1e9:.0f} GB, more "
                           f"than this machine's memory allows ({memory / 1e9:.0f} GB); "
                           "sample in several runs (--seed).")
    finger = load_finger(args.finger)
    ws = sample_workspace(finger, args.n, seed=args.seed, coupled=args.coupled,
                          method="grid" if args.grid else "random")
    lo, hi = ws.bounds
    summary = (f"{plural(len(ws), 'sample')}{' (coupled)' if ws.coupled else ''}; tips within "
               f"x [{lo[0]:.1f}, {hi[0]:.1f}], y [{lo[1]:.1f}, {hi[1]:.1f}], "
               f"z [{lo[2]:.1f}, {hi[2]:.1f}] mm")
    if out is None:
        write_table("-", WORKSPACE_COLUMNS, np.hstack([ws.theta, ws.tips]), fmt="%.17g",
                    progress=progress_of(args))
    else:
        ws.save(out, progress=progress_of(args))
        summary += f"; wrote {out}"
    print(summary, file=sys.stderr)
    return 0
