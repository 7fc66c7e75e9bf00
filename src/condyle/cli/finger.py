"""``condyle finger ACTION``: one finger from the command line, of the shape of ``condyle hand``.

The actions are the finger commands that were top-level (``condyle fk``,
``condyle fit-finger``, ...), built by the same functions of the same modules
(:mod:`condyle.cli.kinematics`, :mod:`~condyle.cli.ik`, :mod:`~condyle.cli.fitfinger`,
:mod:`~condyle.cli.fitjoint`, :mod:`~condyle.cli.report`): the same flags, the
same work. An action does what the hand's action of that name does (``fk``,
``ik``, ``fit``); the finger's GIF of a solved path is ``animate-path``, not
``animate``, since ``condyle hand animate`` draws a fitted recording. The old
spellings stay as hidden commands (:func:`add_old_command`) that run the
action and say the new spelling in one line on stderr once they have worked.
"""

from __future__ import annotations

import argparse
import importlib

from ._deprecated import deprecation_note

__all__ = ["ACTIONS", "OLD_COMMANDS", "add_action", "add_old_command", "add_old_commands",
           "register"]

_HELP = """\
One finger whose joints move on ellipses (MCP Ad/Ab, MCP, PIP and DIP flexion),
action by action as `condyle hand` is: fk and ik (angles to fingertips and
back), fit (a finger to a landmark recording), animate-path (a GIF of the
finger following one of the paper's paths), track (IK of a recorded path,
checked at the PIP and DIP), workspace (Algorithm 1) and fit-joint (circles
and ellipses fitted to one joint's trajectory). Lengths in mm, angles in rad
unless --degrees. `condyle finger ACTION --help` says each action's flags.
"""

#: Every action: the module whose function adds it (the one the old top-level command is
#: built by), that function's name, and the action's line in ``condyle finger --help``, in
#: its order: a command line imports only its own action's module (tests/test_cli_lazy.py
#: checks the lines against what the functions add).
ACTIONS = {
    "fk": ("kinematics", "add_fk", "fingertip positions for joint angles"),
    "ik": ("ik", "add_ik", "joint angles for fingertip targets (inverse kinematics)"),
    "fit": ("fitfinger", "add_fit", "fit a finger to landmark recordings"),
    "animate-path": ("report", "add_animate_path",
                     "a GIF of the finger following a trajectory"),
    "track": ("fitfinger", "add_track",
              "IK of a recorded fingertip path, checked at the PIP and DIP"),
    "workspace": ("kinematics", "add_workspace", "sample the fingertip workspace (Algorithm 1)"),
    "fit-joint": ("fitjoint", "add_fit_joint", "circle and ellipse fits of a joint's trajectory"),
}
#: The finger's old top-level commands -> the action each one now is.
OLD_COMMANDS = {"fk": "fk", "workspace": "workspace", "ik": "ik", "fit-joint": "fit-joint",
                "fit-finger": "fit", "track": "track", "animate": "animate-path"}


def _named_action(argv):
    """The action ``argv`` names after ``finger``, "" for none, None if unknown (or no finger)."""
    words = [a for a in argv if not a.startswith("-")]
    if not words or words[0] != "finger":
        return None
    word = words[1] if len(words) > 1 else ""
    return word if word in ACTIONS or not word else None


def register(sub, argv=None):
    """Add ``condyle finger`` and its actions to the top-level ``sub``.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The top level's sub-commands.
    argv : list of str, optional
        The command line: only the module of the action it names is imported,
        the other actions are their names and help lines (:data:`ACTIONS`),
        enough for ``condyle finger --help``. None, or an action not known:
        every action's module.
    """
    p = sub.add_parser("finger", help="one finger: fk, ik, fit, animate-path, track, ...",
                       description=_HELP, formatter_class=argparse.RawDescriptionHelpFormatter)
    fs = p.add_subparsers(dest="finger_command", metavar="ACTION")
    fs.required = True
    wanted = None if argv is None else _named_action(argv)
    for action, (module, adder, line) in ACTIONS.items():
        if wanted is None or wanted == action:
            # lazy: `condyle finger fk` loads no fit, no scipy: an action loads its own module
            getattr(importlib.import_module(f"{__package__}.{module}"), adder)(fs, action)
        else:
            fs.add_parser(action, help=line)


def add_action(sub, name, action, description):
    """Add the parser of the finger action ``action``, named ``name``, to ``sub``; return it.

    Its line in the list of commands is the action's in :data:`ACTIONS`;
    ``description``, its ``--help`` text, is shown as written.
    """
    return sub.add_parser(name, help=ACTIONS[action][2], description=description,
                          formatter_class=argparse.RawDescriptionHelpFormatter)


def _noted(func, old, new):
    """``func``, noting first that the command ``old`` is spelled ``new`` now."""
    def run(args):
        deprecation_note(old, old, new)
        return func(args)

    return run


def add_old_command(sub, add, old):
    """Add the old top-level command ``old``: the finger action it now is, hidden.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The top level's sub-commands.
    add : callable
        The function that adds the action (``add(sub, name)``, returning its parser).
    old : str
        The old command's name (a key of :data:`OLD_COMMANDS`).

    Returns
    -------
    argparse.ArgumentParser
        The old command's parser: the action's flags, left out of ``condyle
        --help`` (and of the generated flag table), its own ``--help`` naming
        the new spelling first; once it has run, a note on stderr names
        ``condyle finger ACTION`` (:func:`condyle.cli._deprecated.take_notes`).
    """
    parser = add(sub, old)
    new = f"condyle finger {OLD_COMMANDS[old]}"
    sub._choices_actions = [a for a in sub._choices_actions if a.dest != old]
    parser.description = (f"The old spelling of `{new}`, the same command.\n\n"
                          f"{parser.description or ''}")
    parser.set_defaults(func=_noted(parser.get_default("func"), parser.prog, new))
    return parser


def add_old_commands(sub, module):
    """Add the old top-level commands of the actions that ``module`` adds.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The top level's sub-commands.
    module : str
        The full name of one of this package's modules (its ``__name__``):
        every old command of :data:`OLD_COMMANDS` whose action that module adds
        (:data:`ACTIONS`) is added by :func:`add_old_command`, in that table's order.
    """
    for old, action in OLD_COMMANDS.items():
        name, adder, _ = ACTIONS[action]
        if f"{__package__}.{name}" == module:
            add_old_command(sub, getattr(importlib.import_module(module), adder), old)
