"""``condyle fit-joint``: circle and ellipse fits of one joint's planar trajectory."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from ..errors import CondyleError, DataFileError
from ..fit.crossval import DEFAULT_K, compare_models, cross_validate
from ..fit.planar import METHODS, PAPER_SOLVERS, SCORES, fit_circle, fit_ellipse
from ..fit.plane import fit_plane
from ..tables import atomic_write, read_table, write_table
from ._common import (
    add_json_and_output,
    add_quiet_option,
    frame_bounds,
    json_text,
    output_path,
    parse_floats,
)
from ._deprecated import MODEL_CHOICES, add_alias, model_type
from ._outputs import add_input, add_value
from .finger import add_action, add_old_commands

_HELP = """\
Fit a circle and/or an ellipse to one joint's trajectory in a plane, and score
them with the paper's error measure (each point's distance from the model point
at its angle, over that point's distance from the centre; MSE the mean of
squares) and by the orthogonal distance in mm.

FILE is a recording condyle reads (OptiTrack .mat, Leap Motion text, markers
CSV, Motive CSV, C3D): the trajectory is the DISTAL marker minus the PROXIMAL
one (--markers; with two markers, the second minus the first, e.g. the
fingertip minus the intermediate phalanx of the paper's Data1.mat), or FILE is
a CSV with columns x,y (mm) holding the planar points themselves. --plane picks
the two coordinates (default x,y as in the paper) or projects onto the points'
best-fit plane. Frames with a dropped marker are left out.

The paper's DIP experiment:
  condyle fit-joint Data1.mat --frames 1000:2500 --centre 70,45 --method paper

Methods: geometric (default; orthogonal distance, recovers a known curve),
metric (minimises the paper's measure), paper (the authors' procedure: the
circle's rms radius, and one equation for the ellipse's two semi-axes solved
from (10, 5); needs --centre). Output: a summary on stdout; -o OUT.csv writes
each point's errors, -o OUT.json (or --json) the fitted numbers.
"""

_PLANES = {"xy": (0, 1), "xz": (0, 2), "yz": (1, 2)}
# --model's joint models -> the curve the library fits.
_CURVES = {"elliptic": "ellipse", "circular": "circle", "both": "both"}


def register(sub):
    add_old_commands(sub, __name__)


def add_fit_joint(sub, name):
    """Add the fit-joint command, named ``name``, to ``sub``; return its parser."""
    p = add_action(sub, name, "fit-joint", _HELP)
    add_input(p, "file", metavar="FILE", help="a recording, or a CSV with columns x,y (mm)")
    frames = add_value(p, "--frames", metavar="A:B",
                       help="the frames to use, 1-based and inclusive (e.g. 1000:2500; default "
                            "all)")
    add_alias(p, "--rows", frames)
    add_value(p, "--markers", metavar="PROXIMAL,DISTAL",
              help="the marker names: the trajectory is DISTAL minus PROXIMAL (one name: "
                   "that marker itself)")
    p.add_argument("--plane", choices=[*_PLANES, "fit"], default="xy",
                   help="the two coordinates to fit (default xy, the paper's), or 'fit' to "
                        "project onto the points' best-fit plane (then --centre must be 'fit')")
    add_value(p, "--centre", "--center", default="fit", metavar="X,Y|fit",
              help="the centre of rotation in the plane's coordinates, mm, or 'fit' "
                   "(default)")
    p.add_argument("--model", type=model_type(p.prog), choices=MODEL_CHOICES, default="both",
                   help="which curve(s) to fit: an ellipse, a circle or both (default both)")
    p.add_argument("--method", choices=METHODS, default="geometric",
                   help="fitting method (default geometric)")
    p.add_argument("--rotated", action="store_true",
                   help="fit the ellipse's rotation too (default axis-aligned: a on x, b on y)")
    p.add_argument("--solver", choices=PAPER_SOLVERS, default=PAPER_SOLVERS[0],
                   help="solver of the paper's ellipse equation (--method paper; default "
                        "levenberg-marquardt, MATLAB's fsolve on a non-square system)")
    p.add_argument("--cv", type=int, default=0, metavar="K",
                   help=f"also K-fold cross-validate (contiguous folds; e.g. {DEFAULT_K})")
    p.add_argument("--score", choices=SCORES, default="paper",
                   help="how --cv scores held-out points: the paper's measure (default), its "
                        "radial variant, or the orthogonal distance")
    add_json_and_output(p, "write the numbers as JSON (to -o, or to stdout instead of the summary)",
                        "OUT", "write each point's errors (.csv) or the numbers (.json)")
    add_quiet_option(p)
    p.set_defaults(func=run)
    return p


def _is_planar_csv(path):
    """Whether `path` is a CSV whose header has columns x and y."""
    if path.suffix.lower() != ".csv":
        return False
    try:
        with open(path, encoding="utf-8-sig") as fh:
            for line in fh:
                if line.strip() and not line.lstrip().startswith("#"):
                    names = [c.strip() for c in line.split(",")]
                    return "x" in names and "y" in names
    except (OSError, UnicodeDecodeError):
        return False
    return False


def _load(args):
    """(points (n, 3) or (n, 2), frame numbers (n,), description, rows) of the trajectory."""
    path = Path(args.file)
    if not path.is_file():
        raise CondyleError(f"{path}: no such file.")
    if _is_planar_csv(path):
        if args.markers:
            raise CondyleError(f"--markers: {path} holds planar points (x, y), not markers.")
        values, _ = read_table(path, ["x", "y"])
        first, last = frame_bounds(args.frames, len(values))
        frames = np.arange(first, last + 1)
        return values[first - 1:last], frames, "planar points", (first, last)
    # lazy: `condyle --help` stays fast: a command loads this when it runs
    from ..io import read_recording

    rec = read_recording(path)
    names = list(rec.names)
    if args.markers:
        wanted = [m.strip() for m in args.markers.split(",")]
        if len(wanted) not in (1, 2) or not all(wanted):
            raise CondyleError(f"--markers {args.markers!r}: expected PROXIMAL,DISTAL or one name.")
        missing = [m for m in wanted if m not in names]
        if missing:
            raise CondyleError(f"--markers: {path} has no marker {missing[0]!r} (it has "
                               f"{', '.join(names)}).")
    elif len(names) in (1, 2):
        wanted = names
    else:
        raise CondyleError(f"{path} has {len(names)} markers ({', '.join(names)}); name the two "
                           "with --markers PROXIMAL,DISTAL.")
    markers = np.asarray(rec.markers, dtype=float)
    first, last = frame_bounds(args.frames, len(markers))
    sl = slice(first - 1, last)
    track = markers[sl, names.index(wanted[-1])]
    if len(wanted) == 2:
        track = track - markers[sl, names.index(wanted[0])]
        what = f"{wanted[1]} - {wanted[0]}"
    else:
        what = wanted[0]
    frames = np.asarray(rec.frame_numbers)[sl]
    return track, frames, what, (first, last)


def _planar(args, points):
    """(xy (n, 2), coordinate description, plane or None)."""
    if points.shape[1] == 2:
        if args.plane not in ("xy",):
            raise CondyleError(f"--plane {args.plane}: {args.file} holds planar points x, y.")
        return points, "x, y", None
    if args.plane == "fit":
        plane = fit_plane(points, up=(0.0, 0.0, 1.0), x_hint=(1.0, 0.0, 0.0))
        return plane.project(points), "best-fit plane", plane
    i, j = _PLANES[args.plane]
    return points[:, [i, j]], f"{'xyz'[i]}, {'xyz'[j]}", None


def _centre(args, plane):
    if args.centre.strip().lower() == "fit":
        return None
    if plane is not None:
        raise CondyleError("--plane fit: the plane's coordinates depend on the data, so the "
                           "centre must be fitted (--centre fit).")
    return parse_floats(args.centre, 2, "--centre")


def _fits(args, xy, centre):
    fits, curve = {}, _CURVES[args.model]
    if curve in ("circle", "both"):
        fits["circle"] = fit_circle(xy, centre, args.method)
    if curve in ("ellipse", "both"):
        fits["ellipse"] = fit_ellipse(xy, centre, args.method, rotated=args.rotated,
                                      solver=args.solver)
    return fits


def _cv(args, xy, centre):
    if args.cv == 0:
        return None
    if args.cv < 2 or args.cv > len(xy):
        raise CondyleError(f"--cv {args.cv}: expected 2 <= K <= {len(xy)} (the points).")
    ellipse_options = {"rotated": args.rotated, "solver": args.solver}
    curve = _CURVES[args.model]
    if curve == "both":
        return compare_models(xy, args.cv, centre=centre, method=args.method, score=args.score,
                              ellipse_options=ellipse_options)
    options = ellipse_options if curve == "ellipse" else {}
    return cross_validate(xy, curve, args.cv, centre=centre, method=args.method,
                          score=args.score, **options)


def _describe(fit):
    if fit.model == "circle":
        shape = f"r = {fit.radius:.3f} mm"
    else:
        shape = f"a = {fit.axes[0]:.3f} mm, b = {fit.axes[1]:.3f} mm"
        if fit.rotated:
            shape += f", rotated {np.degrees(fit.rotation):.2f} deg"
    label = fit.method + (f", {fit.solver}" if getattr(fit, "solver", None) else "")
    centre = (f"; centre ({fit.centre[0]:.3f}, {fit.centre[1]:.3f}) mm" if fit.centre_fitted
              else "")
    status = "" if fit.success else f"  FAILED: {fit.message.split('; ', 1)[-1]}"
    return (f"{fit.model:8s}({label}): {shape}{centre}; MSE {fit.mse:.5f} (paper's measure), "
            f"rms distance {fit.rms:.3f} mm{status}")


def _summary(args, info, fits, cv):
    first, last = info["rows"]
    where = ("centre fitted" if info["centre"] is None
             else f"centre ({info['centre'][0]:g}, {info['centre'][1]:g}) mm")
    lines = [f"{Path(args.file).name}: {info['n_points']} points (rows {first}-{last}"
             f"{', ' + str(info['dropped']) + ' dropped' if info['dropped'] else ''}; "
             f"{info['what']}; {info['coordinates']}), {where}"]
    if info.get("plane"):
        lines.append(f"  {info['plane']}")
    lines += [_describe(f) for f in fits.values()]
    if len(fits) == 2:
        lines.append(f"ellipse / circle MSE: {_ratio(fits):.1%}")
    if cv is not None:
        lines.append(cv.message)
    return "\n".join(lines)


def _ratio(fits):
    """Ellipse over circle MSE; infinite when the circle's is 0 (exact points) or not finite."""
    e, c = fits["ellipse"].mse, fits["circle"].mse
    return e / c if np.isfinite(c) and c > 0 and np.isfinite(e) else float("inf")


def _as_json(info, fits, cv):
    out = {**info, "fits": {name: f.to_dict() for name, f in fits.items()}}
    if info["centre"] is not None:
        out["centre"] = [float(c) for c in info["centre"]]
    if len(fits) == 2:
        out["ratio"] = _ratio(fits)
    if cv is not None:
        out["cv"] = cv.to_dict()
    return json_text(out)


def _write_points(out, frames, xy, fits):
    columns, cols = ["frame", "x", "y"], [frames, xy[:, 0], xy[:, 1]]
    for name, f in fits.items():
        columns += [f"{name}_error", f"{name}_distance_mm"]
        cols += [f.errors, f.distances]
    write_table(out, columns, np.column_stack(cols),
                comment="condyle fit-joint: x, y in mm (the fitted plane's coordinates); "
                        "error = the paper's measure; distance = signed orthogonal distance")


def run(args):
    out = output_path(args.output, args.file)
    points, frames, what, rows = _load(args)
    keep = np.all(np.isfinite(points), axis=1)
    if not keep.any():
        raise DataFileError(args.file, f"rows {rows[0]}:{rows[1]} hold no frame with the "
                                       "marker(s) present")
    points, frames = points[keep], frames[keep]
    xy, coordinates, plane = _planar(args, points)
    centre = _centre(args, plane)
    fits = _fits(args, xy, centre)
    cv = _cv(args, xy, centre)
    info = {"file": str(args.file), "rows": list(rows), "n_points": len(xy),
            "dropped": int((~keep).sum()), "what": what, "coordinates": coordinates,
            "centre": centre, "method": args.method,
            "plane": plane.message if plane is not None else None}
    as_json = args.json or (out is not None and out.suffix.lower() == ".json")
    if out is not None:
        if as_json:
            with atomic_write(out) as fh:
                fh.write(_as_json(info, fits, cv))
        else:
            _write_points(out, frames, xy, fits)
    if args.json and out is None:
        sys.stdout.write(_as_json(info, fits, cv))
    else:
        print(_summary(args, info, fits, cv))
        if out is not None and not args.quiet:
            print(f"wrote {out}", file=sys.stderr)
    failed = [f.message for f in fits.values() if not f.success]
    for message in failed:
        print(f"condyle fit-joint: fit failed: {message}", file=sys.stderr)
    return 1 if failed else 0
