"""The ``condyle`` command line: a thin layer over the public API.

Each sub-command lives in a module of this package that defines
``register(subparsers)``; errors the user can fix (a bad file, a bad option)
are printed as one line on stderr with exit status 2, never as a traceback.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import importlib.util
import os
import sys

from .._version import __version__
from ..errors import CondyleError
from ._deprecated import take_notes
from ._interrupt import INTERRUPT_GRACE, interrupt_guard
from ._outputs import check_outputs, command_name
from .finger import ACTIONS
from .finger import OLD_COMMANDS as FINGER_OLD_COMMANDS

__all__ = ["COMMANDS", "INTERRUPT_GRACE", "OLD_COMMANDS", "build_parser", "main"]

# Sub-command modules, in the order their commands appear in --help.
_COMMAND_MODULES = ("finger", "kinematics", "ik", "fitjoint", "fitfinger", "report", "export",
                    "convert", "info", "plotcmd", "batch", "hand")
# The modules of a group whose register() takes the command line, to import only the
# module of the action it names.
_GROUPS = ("finger",)
#: Every top-level command: the module that registers it and its line in ``condyle --help``,
#: so that a command line imports only its own command's module (``condyle batch`` loads no
#: fit, no scipy, no numba; ``condyle --help`` none). What the modules register is checked
#: against it (tests/test_cli_lazy.py).
COMMANDS = {
    "finger": ("finger", "one finger: fk, ik, fit, animate-path, track, ..."),
    "reproduce": ("report", "run the paper's experiments and write the report"),
    "demo": ("report", "reproduce the paper on ../shared/data, or the simulations"),
    "export": ("export", "write a finger or hand as a MuJoCo or OpenSim model"),
    "convert": ("convert", "convert a recording to TRC, markers CSV or C3D"),
    "info": ("info", "what a recording holds: frames, rate, markers, gaps"),
    "plot": ("plotcmd", "a recording's raw markers in 3-D and over time"),
    "batch": ("batch", "run a study (many subjects and recordings)"),
    "hand": ("hand", "the whole hand: fk, ik, fit, animate"),
}
#: The finger's old top-level commands, left out of ``condyle --help``: the module that
#: registers each (:func:`condyle.cli.finger.add_old_command`); ``condyle fk`` is
#: ``condyle finger fk`` with a note (:data:`condyle.cli.finger.OLD_COMMANDS`).
OLD_COMMANDS = {old: ACTIONS[new][0] for old, new in FINGER_OLD_COMMANDS.items()}

_DESCRIPTION = """\
Kinematics of a finger whose joints move on ellipses (MCP Ad/Ab, MCP, PIP and
DIP flexion). Lengths are millimetres; angles are radians unless a flag or a
column name says degrees (--degrees, theta1_deg). Angle files are CSV with the
header theta1,theta2,theta3,theta4; point files are CSV with the header x,y,z.
A finger is `paper` (the paper's simulation values), `paper-elliptic`, or a
TOML file written by `Finger.to_file`. Output CSVs are a header row and
numbers (numpy and pandas load them as they are); what a file holds is in
NAME.csv.json beside it. Long commands draw progress bars on stderr when it is
a terminal; --quiet turns them off. One finger's commands are `condyle finger
ACTION`, the hand's `condyle hand ACTION` (the old `condyle fk`, `ik`,
`fit-finger`, `track`, `animate`, `workspace` and `fit-joint` still work, with
a note naming the new spelling).
"""


class _Parser(argparse.ArgumentParser):
    """argparse, but a usage error is one line (the usage block is in --help).

    ``commands`` maps each sub-command's name to its parser (top level only).
    """

    commands: dict

    def error(self, message):
        line = " ".join(str(message).split())
        self.exit(2, f"{self.prog}: error: {line} (see {self.prog} --help)\n")


def _named_command(argv):
    """The command ``argv`` names (its first word not an option), "" for none, None if unknown."""
    word = next((a for a in argv if not a.startswith("-")), "")
    return word if word in COMMANDS or word in OLD_COMMANDS or not word else None


def _module_of(command):
    """The module that registers ``command`` ("" for none)."""
    return COMMANDS[command][0] if command in COMMANDS else OLD_COMMANDS.get(command, "")


def build_parser(argv=None):
    """The ``condyle`` parser: every command's, from the modules in ``_COMMAND_MODULES``.

    Parameters
    ----------
    argv : list of str, optional
        The command line it is for: only the module of the command it names
        is imported, the other commands are their names and help lines
        (:data:`COMMANDS`), enough for ``condyle --help`` and for a usage
        error. None, or a command not known: every command's module.

    Raises
    ------
    CondyleError
        When one of those modules is missing (the install is incomplete).
    """
    parser = _Parser(
        prog="condyle",
        description=_DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"condyle {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    parser.commands = sub.choices
    wanted = None if argv is None else _named_command(argv)
    for name in _COMMAND_MODULES:
        full = f"{__name__}.{name}"
        if importlib.util.find_spec(full) is None:  # a broken install, never a choice
            raise CondyleError(f"{full}: the module of a command is missing; condyle's "
                               "install is incomplete (reinstall it).")
        if wanted is None or _module_of(wanted) == name:
            register = importlib.import_module(full).register
            register(sub, argv) if name in _GROUPS else register(sub)
            continue
        for command, (module, line) in COMMANDS.items():  # named, not imported
            if module == name:
                sub.add_parser(command, help=line)
        for command, module in OLD_COMMANDS.items():  # named, not listed in --help
            if module == name:
                sub.add_parser(command)
    return parser


def _leaf(parser, command):
    """The parser of ``command`` (its words, ``"finger fk"``) under the top-level ``parser``."""
    for word in command.split():
        sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
        parser = sub.choices[word]
    return parser


def _say(command, text):
    print(f"condyle{' ' + command if command else ''}: {text}", file=sys.stderr, flush=True)


def _run(argv, state):
    take_notes()  # none left from an earlier command line run in this process
    parser = build_parser(sys.argv[1:] if argv is None else argv)
    args, extra = parser.parse_known_args(argv)
    state["command"] = command_name(parser, args)  # "hand fit": errors name the sub-command
    if extra:  # said by the sub-command's parser, so that the message names the command
        _leaf(parser, state["command"]).error(f"unrecognized arguments: {' '.join(extra)}")
    check_outputs(parser, args)  # every command's outputs, before it reads or writes anything
    status = int(args.func(args) or 0)
    for line in take_notes():  # an old spelling: said once it has worked
        print(line, file=sys.stderr, flush=True)
    return status


def main(argv=None):
    """Run the command line; return the exit status.

    A user's error is one line on stderr and status 2; Ctrl-C is one line and
    status 130 (within :data:`INTERRUPT_GRACE` seconds, see
    :mod:`condyle.cli._interrupt`), whatever was being written is removed.
    """
    state = {"command": None}
    with interrupt_guard(lambda: _say(state["command"], "interrupted")):
        try:
            return _run(argv, state)
        except CondyleError as exc:
            _say(state["command"], f"error: {exc}")
            return 2
        except MemoryError as exc:
            detail = f" ({exc})" if str(exc) else ""
            _say(state["command"], f"error: out of memory{detail}; ask for less (a smaller "
                                   "-n, fewer frames or targets).")
            return 2
        except BrokenPipeError:
            # The reader of stdout went away (| head): not an error of ours.
            with contextlib.suppress(OSError):
                sys.stdout = open(os.devnull, "w")  # noqa: SIM115 - keep the exit quiet
            return 0
        except OSError as exc:
            where = f"{exc.filename}: " if getattr(exc, "filename", None) else ""
            _say(state["command"], f"error: {where}{exc.strerror or exc}")
            return 2
        except KeyboardInterrupt:
            _say(state["command"], "interrupted")
            return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
