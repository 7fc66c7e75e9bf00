"""``condyle fit-finger`` and ``condyle track``: fit a finger to landmarks, track with it."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from ..errors import CondyleError
from ..fingerfile import format_finger
from ..fit.finger import MODELS, REGISTRATIONS, fit_finger, landmark_distances
from ..fit.register import register_finger
from ..tables import write_table
from ._common import (
    add_json_and_output,
    add_json_option,
    add_markers_option,
    add_quiet_option,
    add_rate_option,
    finger_input,
    frame_bounds,
    load_finger,
    output_path,
    progress_of,
    write_json,
)
from ._outputs import STDOUT, add_input, add_output, add_value
from .finger import add_action, add_old_commands

_FIT_HELP = """\
Fit a finger to a recording of its five landmarks (metacarpal base, MCP, PIP,
DIP, fingertip; e.g. a Leap Motion text file of 15 columns): register the
recording into the finger's frame (origin at the MCP, z along the metacarpal,
y toward the palm), take the bone lengths from the landmark distances, and
fit the joints' semi-axes, the bones and the PIP-DIP coupling alpha by
nonlinear least squares over all frames, with held-out frames to compare
models. -o writes the fitted finger as TOML (Finger.from_file reads it).

Registration: 'rigid' for a hand that keeps still (one transform);
'per-frame' for a hand that moves; 'per-frame-plane' (default) also takes
the hand's roll about the metacarpal from each frame's finger plane, as the
Leap Motion recordings need. Lengths in mm.

  condyle fit-finger Circle.txt -o finger.toml --model both
"""

_TRACK_HELP = """\
Solve the inverse kinematics of a recorded fingertip path (the frames A:B,
1-based and inclusive) and compare the PIP and DIP that the solved angles
predict with the recorded ones -- the IK never sees them, so they test the
finger model, where the fingertip error cannot.

--finger fit (default) fits a finger to the rest of the recording, the
tracked frames held out; --finger paper uses the paper's simulation finger,
or give a TOML file. --mapping fit (default) maps the recording into the
finger's frame by registration; --mapping paper is the authors' own mapping
(fingertip minus MCP, y + 65 mm, z + 140 mm, no rotation).

  condyle track Circle.txt --frames 3030:3200
  condyle track Circle.txt --frames 3030:3200 --finger paper --mapping paper

Output: a summary on stdout; --json prints the numbers as JSON instead;
-o OUT.csv writes each frame's angles, tip and errors (-o OUT.json the numbers).
"""


def _add_fit_options(p):
    p.add_argument("--registration", choices=REGISTRATIONS, default="per-frame-plane",
                   help="how the recording is put into the finger's frame (default "
                        "per-frame-plane)")
    p.add_argument("--holdout", type=float, default=0.2, metavar="F",
                   help="fraction of frames held out of the fit, in contiguous blocks "
                        "(default 0.2)")
    p.add_argument("--length-tolerance", type=float, default=None, metavar="F",
                   help="leave out frames whose bones differ from the median by more than "
                        "this fraction (e.g. 0.005 for Leap Motion, which rescales its hand "
                        "now and then; default keep all)")
    add_markers_option(p, "which markers are the five landmarks",
                       "the landmark names, or a file's five markers in order")
    add_rate_option(p)
    add_quiet_option(p)


def register(sub):
    add_old_commands(sub, __name__)


def add_fit(sub, name):
    """Add the finger fit command, named ``name``, to ``sub``; return its parser."""
    p = add_action(sub, name, "fit", _FIT_HELP)
    add_input(p, "file", metavar="FILE", help="a recording of the five landmarks")
    add_output(p, "-o", "--output", stdout=True, metavar="OUT.toml",
               help="write the fitted finger (- for stdout; with --model both: OUT.toml "
                    "the elliptic, OUT.circular.toml the circular)")
    p.add_argument("--model", choices=[*MODELS, "both"], default="elliptic",
                   help="joint model to fit (default elliptic)")
    add_value(p, "--frames", metavar="A:B",
              help="the frames to fit, 1-based and inclusive (default all)")
    _add_fit_options(p)
    add_json_option(p, "print the numbers as JSON instead of the summary")
    p.set_defaults(func=run_fit)
    return p


def add_track(sub, name):
    """Add the track command, named ``name``, to ``sub``; return its parser."""
    t = add_action(sub, name, "track", _TRACK_HELP)
    add_input(t, "file", metavar="FILE", help="a recording of the five landmarks")
    add_value(t, "--frames", metavar="A:B", required=True,
              help="the frames to track, 1-based and inclusive (e.g. 3030:3200)")
    add_input(t, "--finger", default="fit", metavar="FILE|fit|paper",
              help="the finger: 'fit' (fitted to the rest of FILE; default), 'paper', "
                   "'paper-elliptic' or a TOML file")
    t.add_argument("--mapping", choices=["fit", "paper"], default="fit",
                   help="into the finger's frame by registration (fit, default) or the "
                        "authors' offset (paper)")
    t.add_argument("--model", choices=MODELS, default="elliptic",
                   help="with --finger fit: the joint model (default elliptic)")
    _add_fit_options(t)
    add_json_and_output(t, "print the numbers as JSON instead of the summary", "OUT",
                        "write each frame's numbers (.csv) or the summary numbers (.json)")
    t.set_defaults(func=run_track)
    return t


# ---------------------------------------------------------------------- shared


def load_landmarks(path, markers=None, rate=None):
    """(landmarks (n, 5, 3) mm with NaN where dropped, mask (n, 5)) from any recording.

    ``markers``: a finger marker map (a file or a layout's name) naming the landmarks.
    """
    # lazy: `condyle --help` stays fast: a command loads these when it runs
    from ..io import read_recording
    from ..landmarks import select_landmarks
    from ..markers import MarkerMap

    mm = None if markers is None else MarkerMap.load(markers).check_model("finger")
    path = Path(path)
    if not path.is_file():
        raise CondyleError(f"{path}: no such file.")
    rec = read_recording(path, rate=rate)
    return select_landmarks(rec) if mm is None else mm.landmarks(rec)


def _check_options(args):
    if not 0 <= args.holdout < 1:
        raise CondyleError(f"--holdout {args.holdout}: expected a fraction in [0, 1).")
    if args.length_tolerance is not None and not args.length_tolerance > 0:
        raise CondyleError(f"--length-tolerance {args.length_tolerance}: expected a positive "
                           "fraction.")


def _length_warning(landmarks, args):
    """A note when the bones vary, which a fixed finger cannot follow."""
    if args.length_tolerance is not None:
        return None
    d = landmark_distances(landmarks)
    d = d[np.all(np.isfinite(d), axis=1)]
    if not len(d):
        return None
    spread = float(np.max(np.abs(d / np.median(d, axis=0) - 1)))
    if spread > 0.01:
        return (f"note: the recorded bones vary by up to {100 * spread:.1f}% of their median; "
                "--length-tolerance leaves such frames out of the fit")
    return None


# ---------------------------------------------------------------------- fit-finger


def run_fit(args):
    _check_options(args)
    out = output_path(args.output, args.file)
    to_stdout = args.output == STDOUT
    if to_stdout and (args.model == "both" or args.json):
        why = ("--model both writes two fingers" if args.model == "both" else
               "--json writes to standard output too")
        raise CondyleError(f"-o -: {why}; give -o a file name.")
    if out is not None and out.suffix.lower() != ".toml":
        raise CondyleError(f"-o {args.output}: expected a .toml file for the finger.")
    if out is not None and args.model == "both":
        for model in MODELS[1:]:  # written beside -o: check those too
            output_path(out.with_suffix(f".{model}.toml"), args.file)
    landmarks, mask = load_landmarks(args.file, args.markers, args.rate)
    first, last = frame_bounds(args.frames, len(landmarks))
    landmarks = landmarks[first - 1:last]
    mask = None if mask is None else mask[first - 1:last]
    models = MODELS if args.model == "both" else (args.model,)
    fits = {}
    for model in models:
        fits[model] = fit_finger(landmarks, model, mask=mask, registration=args.registration,
                                 holdout=args.holdout, length_tolerance=args.length_tolerance,
                                 quiet=progress_of(args) is not True)
    written = []
    if out is not None:
        for model, fit in fits.items():
            path = out if model == models[0] else out.with_suffix(f".{model}.toml")
            fit.finger.to_file(path)
            written.append(str(path))
    if to_stdout:
        sys.stdout.write(format_finger(fits[models[0]].finger))
    log = sys.stderr if to_stdout else sys.stdout  # the summary, beside the finger
    if args.json:
        payload = {"file": str(args.file), "frames": [first, last],
                   "fits": {m: f.to_dict() for m, f in fits.items()}, "written": written}
        write_json(None, payload)
        return 0
    print(f"{args.file}: frames {first}-{last}, registration {args.registration}", file=log)
    note = _length_warning(landmarks, args)
    if note:
        print(note, file=log)
    for fit in fits.values():
        print(fit.summary(), file=log)
    if len(fits) == 2:
        e, c = fits["elliptic"], fits["circular"]
        better = "elliptic" if e.holdout_rms < c.holdout_rms else "circular"
        print(f"held-out rms: elliptic {e.holdout_rms:.4f} mm, circular {c.holdout_rms:.4f} mm "
              f"({better} lower)", file=log)
    for path in written:
        print(f"wrote {path}", file=log)
    return 0


# ---------------------------------------------------------------------- track


def run_track(args):
    # lazy: `condyle --help` stays fast: a command loads this when it runs
    from ..track import track

    _check_options(args)
    out = output_path(args.output, args.file, finger_input(args.finger))
    if out is not None and out.suffix.lower() not in (".csv", ".json"):
        raise CondyleError(f"-o {args.output}: expected a .csv or .json file.")
    landmarks, mask = load_landmarks(args.file, args.markers, args.rate)
    first, last = frame_bounds(args.frames, len(landmarks))
    fit = None
    if args.finger == "fit":
        seg = np.zeros(len(landmarks), dtype=bool)
        seg[first - 1:last] = True
        fit = fit_finger(landmarks, args.model, mask=mask, holdout=seg,
                         registration=args.registration, length_tolerance=args.length_tolerance,
                         quiet=progress_of(args) is not True)
        finger = fit.finger
    else:
        finger = load_finger(args.finger)
    if args.mapping == "paper":
        mapping = "paper"
    elif fit is not None:
        mapping = fit.transform
    else:
        per_frame = args.registration != "rigid"
        mapping = register_finger(
            landmarks, mask=mask, per_frame=per_frame,
            plane="frame" if args.registration == "per-frame-plane" else "recording",
        ).transform
    res = track(finger, landmarks, mapping=mapping, frames=(first, last))

    payload = res.to_dict()
    payload["file"] = str(args.file)
    payload["finger"] = args.finger
    if fit is not None:
        payload["fit"] = fit.to_dict()
    if out is not None:
        if out.suffix.lower() == ".csv":
            columns, values = res.table()
            write_table(out, columns, values,
                        comment=f"condyle track {args.file} --frames {first}:{last}: "
                                f"{res.message}", progress=progress_of(args))
        else:
            write_json(out, payload)
    if args.json:
        write_json(None, payload)
        return 0
    finger_text = args.finger if fit is None else f"fitted {args.model} ({fit.message})"
    print(f"{args.file}: finger {finger_text}")
    if fit is not None:
        note = _length_warning(landmarks, args)
        if note:
            print(note)
    print(res.summary())
    if out is not None:
        print(f"wrote {out}")
    return 0
