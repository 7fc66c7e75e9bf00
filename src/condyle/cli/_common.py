"""Helpers shared by the sub-commands: finger options, angle files, output."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .._validation import CondyleError
from ..finger import Finger

FINGER_HELP = (
    "the finger: 'paper' (the paper's simulation values, circular joints), "
    "'paper-elliptic' (its elliptic set), or a TOML file written by Finger.to_file "
    "(default: paper)"
)


def add_finger_option(parser):
    parser.add_argument("--finger", default="paper", metavar="FILE|paper", help=FINGER_HELP)


def load_finger(spec):
    """A finger from a command-line value: 'paper', 'paper-elliptic' or a TOML path."""
    if spec in ("paper", None):
        return Finger.paper()
    if spec in ("paper-elliptic", "paper_elliptic"):
        return Finger.paper_elliptic()
    path = Path(spec)
    if not path.is_file():
        raise CondyleError(f"--finger {spec}: no such file (or use 'paper').")
    return Finger.from_file(path)


def output_path(value):
    """``-`` or None for stdout, else a Path whose folder must exist."""
    if value in (None, "-"):
        return None
    path = Path(value)
    if path.parent and not path.parent.exists():
        raise CondyleError(f"-o {value}: the folder {path.parent} does not exist.")
    return path


def parse_floats(text, n, name):
    """A comma-separated list of ``n`` numbers from the command line."""
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        raise CondyleError(f"{name} {text!r}: expected {n} comma-separated numbers.") from None
    if len(values) != n:
        raise CondyleError(
            f"{name} {text!r}: expected {n} comma-separated numbers, got {len(values)}."
        )
    if not np.all(np.isfinite(values)):
        raise CondyleError(f"{name} {text!r}: expected finite numbers.")
    return np.array(values)
