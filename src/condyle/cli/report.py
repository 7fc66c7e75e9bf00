"""``condyle reproduce``, ``condyle finger animate-path`` and ``condyle demo``.

``condyle animate`` is the old spelling of ``condyle finger animate-path``
(:func:`condyle.cli.finger.add_old_command`).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .._words import plural
from ..errors import CondyleError
from ..tables import same_file
from ._common import (
    add_finger_option,
    add_quiet_option,
    command_of,
    finger_input,
    load_finger,
    output_path,
    progress_of,
    say,
)
from ._outputs import add_folder_output, add_input, add_output, add_value
from .finger import add_action, add_old_commands

#: Where ``condyle demo`` looks for the paper's recordings, relative to the current folder.
DEMO_DATA = "../shared/data"
DEMO_OUT = "demo-output"
REPRODUCE_OUT = "condyle-report"
TRAJECTORIES = ("heart", "circle", "line", "square")
IK_METHODS = ("newton", "pcl")

_REPRODUCE_HELP = """\
Run every experiment of the paper and write a report: report.md, report.html
(self-contained, figures embedded), results.json and the figures as PNG, into
the -o folder. The report's table puts each published number beside condyle's,
from the paper's procedure and from condyle's better one.

The experiments on recorded data need the paper's recordings (Data1.mat,
Circle.txt, rectangular.txt) in the --data folder; without --data, or when a
file is missing, those experiments are listed as skipped and the simulations
still run. An experiment that fails (e.g. on a corrupt file) is reported with
the reason and the others run. Progress goes to stderr: one line as each
experiment ends and, at a terminal, bars for the long ones (--quiet: none).
Exit status: 0 when no experiment failed, 1 when any did (the
report is written either way), 2 on a bad option.
"""

_ANIMATE_HELP = """\
Solve the inverse kinematics of one of the paper's trajectories and write a
GIF of the finger following it: bones, each joint's ellipse, the desired path
and the fingertip's trace. Points the IK could not reach are marked.
Long paths are subsampled to at most --max-frames frames. (`condyle hand
animate` is another task: it fits a recording and draws the fitted hand.)
"""

_DEMO_HELP = f"""\
What `make demo` runs: `condyle reproduce` on the paper's recordings in
{DEMO_DATA} (relative to the current folder) when that folder exists, else
on the simulated experiments alone; then prints where the report is.
"""


def register(sub):
    # lazy: `condyle --help` stays fast: a command loads this when it runs
    from ..report.runner import EXPERIMENTS

    names = ", ".join(e.name for e in EXPERIMENTS)
    r = sub.add_parser("reproduce", help="run the paper's experiments and write the report",
                       description=_REPRODUCE_HELP,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    add_input(r, "--data", metavar="DIR",
              help="folder of the paper's recordings (default: none, simulations only)")
    add_folder_output(r, "-o", "--output", metavar="DIR", default=REPRODUCE_OUT,
                      help=f"output folder, created if needed (default: {REPRODUCE_OUT})")
    add_value(r, "--only", metavar="NAME[,NAME...]",
              help=f"run only these experiments, of: {names}")
    add_quiet_option(r)
    r.set_defaults(func=run_reproduce)
    add_old_commands(sub, __name__)
    _add_demo(sub)


def add_animate_path(sub, name):
    """Add the command of a GIF of a solved path, named ``name``, to ``sub``; return its parser."""
    a = add_action(sub, name, "animate-path", _ANIMATE_HELP)
    a.add_argument("--trajectory", required=True, choices=TRAJECTORIES,
                   help="the path: the paper's heart or circle, or a line or a square")
    add_finger_option(a)
    a.add_argument("--method", choices=IK_METHODS, default="newton",
                   help="IK: newton (root finding, exact) or pcl (nearest of the paper's "
                        "point cloud) (default: newton)")
    add_output(a, "-o", "--output", stdout=False, required=True, metavar="OUT.gif",
               help="the GIF to write")
    a.add_argument("--fps", type=int, default=None, metavar="N",
                   help="frames per second (default: 20)")
    a.add_argument("--max-frames", type=int, default=None, metavar="N",
                   help="at most N frames (default: 120)")
    add_quiet_option(a)
    a.set_defaults(func=run_animate)
    return a


def _add_demo(sub):
    d = sub.add_parser("demo", help="reproduce the paper on ../shared/data, or the simulations",
                       description=_DEMO_HELP,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    add_input(d, "--data", metavar="DIR", default=DEMO_DATA,
              help=f"folder of the paper's recordings (default: {DEMO_DATA}); "
                   "when it does not exist only the simulations run")
    add_folder_output(d, "-o", "--output", metavar="DIR", default=DEMO_OUT,
                      help=f"output folder (default: {DEMO_OUT})")
    add_quiet_option(d)
    d.set_defaults(func=run_demo)


def _summary(report, command):
    print(f"condyle {command}: {report.message}")
    for o in report.failed:
        print(f"  failed: {o.name}: {o.reason}")
    for o in report.skipped:
        print(f"  skipped: {o.name}: {o.reason}")
    print(f"Report: {report.paths['html']} (and {report.paths['md'].name}, "
          f"{report.paths['json'].name} and the figures in {report.out_dir})")
    return 0 if report.success else 1


def run_reproduce(args):
    only = None
    if args.only is not None:  # --only "" is a mistake, not "everything"
        only = [n.strip() for n in args.only.split(",") if n.strip()]
        if not only:
            raise CondyleError(f"--only {args.only!r}: expected experiment names.")
    _check_folders(args.data, args.output)
    return _run(args, args.data, args.output, experiments=only)


def _check_folders(data, out):
    if data is not None and same_file(data, out):
        raise CondyleError(f"-o {out}: that is the --data folder; write the report elsewhere.")
    if Path(out).exists() and not Path(out).is_dir():
        raise CondyleError(f"-o {out}: exists and is not a folder.")


def _run(args, data, out, **options):
    # lazy: `condyle --help` stays fast: a command loads these when it runs
    from ..report.runner import Interrupted, reproduce

    log = None if args.quiet else (lambda line: print(line, file=sys.stderr, flush=True))
    try:
        report = reproduce(data, out, log=log, progress=progress_of(args), **options)
    except Interrupted as stop:
        done = len(stop.report.outcomes) - sum(o.reason == "not run: interrupted"
                                               for o in stop.report.outcomes)
        say(args, f"interrupted; the report of the {plural(done, 'experiment')} run is in "
                  f"{stop.report.paths['html']}")
        return 130
    return _summary(report, args.command)


def run_demo(args):
    data = Path(args.data)
    _check_folders(data if data.is_dir() else None, args.output)
    if not data.is_dir():
        print(f"condyle demo: no data folder at {data} (from {Path.cwd()}); "
              "running the simulated experiments only.", file=sys.stderr)
        data = None
    return _run(args, data, args.output)


def run_animate(args):
    # lazy: `condyle --help` stays fast: a command loads these when it runs
    from ..plot.animate import DEFAULT_FPS, MAX_FRAMES, animate_finger
    from ..report.paper import solve_trajectory

    out = output_path(args.output, finger_input(args.finger))
    if out is None or out.suffix.lower() != ".gif":
        raise CondyleError(f"-o {args.output}: the animation is a GIF; name it *.gif.")
    fps = DEFAULT_FPS if args.fps is None else args.fps
    if fps < 1:
        raise CondyleError(f"--fps {args.fps}: expected a positive number of frames per second.")
    frames = MAX_FRAMES if args.max_frames is None else args.max_frames
    if frames < 1:
        raise CondyleError(f"--max-frames {args.max_frames}: expected a positive number.")
    finger = load_finger(args.finger)
    targets, theta, reached = solve_trajectory(finger, args.trajectory, args.method)
    animate_finger(finger, theta, out, targets=targets, reached=reached, fps=fps,
                   max_frames=frames, title=f"{args.trajectory}, {args.method} IK",
                   progress=progress_of(args))
    n_bad = int((~reached).sum())
    note = f"; {n_bad} of {len(reached)} points not reached (marked)" if n_bad else ""
    print(f"condyle {command_of(args)}: wrote {out} ({plural(min(len(theta), frames), 'frame')} at "
          f"{fps} fps{note})")
    return 0
