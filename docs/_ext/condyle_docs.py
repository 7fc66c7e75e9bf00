"""Pages of condyle's documentation that are generated when it is built.

* ``_generated/api.rst``: the API reference, one autosummary entry per public
  module found by walking the package (a module whose dotted name has no part
  starting with ``_``), so a module added to ``condyle`` appears by itself.
* ``_generated/figures/``: the figures of the model page, drawn by
  :mod:`condyle.plot`.
* ``_generated/reproduced.rst``: "the paper reproduced", from the
  ``results.json`` that ``condyle reproduce`` writes. Without one the build
  runs the reproduction (see :func:`find_results`).

The command line needs nothing here: ``cli.rst`` hands the parser that
:func:`condyle.cli.build_parser` builds to sphinx-argparse, so every
sub-command registered there is documented.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import pkgutil
import re
import shutil
import sys
from pathlib import Path

DOCS = Path(__file__).resolve().parents[1]
REPO = DOCS.parent
GENERATED = DOCS / "_generated"
#: Where the build keeps its own reproduction when no results.json is given.
REPRODUCE_DIR = DOCS / "_build" / "reproduce"
#: A file beside that reproduction: the hash of the sources it was run with.
SOURCE_STAMP = "condyle-sources.sha256"
#: Lists in results.json longer than this are summarised, not printed.
MAX_LISTED = 6
#: Significant digits of the numbers on the reproduced page.
DIGITS = 4


# ---------------------------------------------------------------------- API reference
def public_modules(package="condyle"):
    """Dotted names of the package and of every public module in it, sorted.

    Examples
    --------
    >>> names = public_modules()
    >>> names[0], "condyle.ik" in names, any("._" in n for n in names)
    ('condyle', True, False)
    """
    root = __import__(package)
    names = {package}
    for info in pkgutil.walk_packages(root.__path__, f"{package}.",
                                      onerror=_unimportable):
        if not any(part.startswith("_") for part in info.name.split(".")):
            names.add(info.name)
    return sorted(names)


def _unimportable(name):
    raise ImportError(f"cannot import {name} to document it")


def _exported(module):
    """``(name, object)`` of every class, function and exception a module's ``__all__`` lists."""
    import importlib
    import inspect

    mod = importlib.import_module(module)
    for name in getattr(mod, "__all__", ()):
        obj = getattr(mod, name, None)
        if inspect.isclass(obj) or inspect.isfunction(obj):
            yield name, obj


def api_homes(modules=None):
    """Where each re-exported object is documented: ``{dotted path: home path}``.

    One object is often exported at several paths (``condyle.Hand``,
    ``condyle.hand.Hand``, ``condyle.hand.model.Hand``). Its home is the
    shortest of them (the path users import it from); a tie goes to a path
    on the way to the module that defines it, then to the first in order.
    The other paths' pages show the same text without indexing it
    (``:no-index:``), so each object has one entry and every link goes home.
    Only objects exported at more than one path are listed.

    Examples
    --------
    >>> homes = api_homes()
    >>> homes["condyle.hand.model.Hand"], homes["condyle.hand.Hand"]
    ('condyle.Hand', 'condyle.Hand')
    >>> "condyle.Hand" in homes
    False
    """
    paths = {}
    for module in modules or public_modules():
        for name, obj in _exported(module):
            paths.setdefault(id(obj), (obj, []))[1].append(f"{module}.{name}")
    homes = {}
    for obj, names in paths.values():
        if len(names) < 2:
            continue
        defined = f"{obj.__module__}."

        def rank(path, defined=defined):
            module = path.rsplit(".", 1)[0]
            return path.count("."), not defined.startswith(module + "."), path

        home = min(names, key=rank)
        homes.update({path: home for path in names if path != home})
    return dict(sorted(homes.items()))


def api_page(modules):
    """The text of the API reference's index page."""
    lines = [
        "API reference",
        "=============",
        "",
        "Every public module of condyle, generated from the docstrings when the site is "
        "built. Each module's page lists what it exports (its ``__all__``); the names "
        "re-exported by a package (``condyle.Finger``) are documented there too.",
        "",
        ".. autosummary::",
        "   :toctree: api",
        "",
    ]
    lines += [f"   {name}" for name in modules]
    return "\n".join(lines) + "\n"


# ---------------------------------------------------------------------- model figures
def draw_model_figures(out):
    """The joint and finger figures of the model page, as PNG files in ``out``."""
    import numpy as np

    import condyle
    from condyle import plot

    out.mkdir(parents=True, exist_ok=True)
    plot.save_figure(plot.plot_joint_comparison(), out / "joint.png")
    finger = condyle.Finger.paper_elliptic()
    fig = plot.plot_finger(finger, np.radians([10.0, 20.0, 21.0, 3.0]),
                           title="the paper's elliptic set at theta = (10, 20, 21, 3) degrees")
    plot.save_figure(fig, out / "finger.png")


# ---------------------------------------------------------------------- the paper reproduced
def source_hash(root=REPO / "src" / "condyle"):
    """SHA-256 of condyle's Python sources: a reproduction is reused only for the same code."""
    digest = hashlib.sha256()
    for path in sorted(Path(root).rglob("*.py")):
        digest.update(path.relative_to(root).as_posix().encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()


def data_dir():
    """The recordings: ``CONDYLE_DATA``, else ``../shared/data`` beside the repository."""
    env = os.environ.get("CONDYLE_DATA")
    path = Path(env) if env else REPO.parent / "shared" / "data"
    return path if path.is_dir() else None


def find_results(env=None, run=None):
    """The ``results.json`` the reproduced page is made from.

    ``CONDYLE_RESULTS`` names one (say, ``demo-output/results.json`` after
    ``make demo``); it must exist. Otherwise the build keeps its own run in
    ``_build/reproduce`` and repeats it when condyle's sources have changed
    since, so the page never quotes a number the code no longer gives.

    Parameters
    ----------
    env : mapping, optional
        The environment (default ``os.environ``).
    run : callable, optional
        ``run(data_dir, out_dir)`` writes ``out_dir/results.json`` (default
        :func:`condyle.report.reproduce`, progress on stderr).

    Returns
    -------
    Path
    """
    env = os.environ if env is None else env
    given = env.get("CONDYLE_RESULTS")
    if given:
        path = Path(given)
        if not path.is_file():
            raise FileNotFoundError(
                f"CONDYLE_RESULTS={given}: no such file; run `condyle reproduce -o DIR` "
                "and point it at DIR/results.json, or unset it to let the build run one")
        return path
    stamp = REPRODUCE_DIR / SOURCE_STAMP
    results = REPRODUCE_DIR / "results.json"
    current = source_hash()
    if results.is_file() and stamp.is_file() and stamp.read_text().strip() == current:
        return results
    if REPRODUCE_DIR.exists():
        shutil.rmtree(REPRODUCE_DIR)
    (run or _reproduce)(data_dir(), REPRODUCE_DIR)
    stamp.write_text(current + "\n")
    return results


def _reproduce(data, out):
    from condyle.report import reproduce

    print(f"condyle docs: no results.json; running the reproduction into {out}",
          file=sys.stderr)
    reproduce(data, out, progress=lambda line: print(f"  {line}", file=sys.stderr))


def _number(value):
    if isinstance(value, bool) or value is None:
        return "—" if value is None else str(value)
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return "—" if not math.isfinite(value) else f"{value:.{DIGITS}g}"
    return str(value)


def _flatten(numbers, prefix=""):
    """``(key, text)`` for every scalar or short list of numbers in a nested dict."""
    for key, value in numbers.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            yield from _flatten(value, f"{name}.")
        elif isinstance(value, list):
            numeric = all(isinstance(v, int | float | type(None)) for v in value)
            if numeric and len(value) <= MAX_LISTED:
                yield name, "(" + ", ".join(_number(v) for v in value) + ")"
            else:
                yield name, f"{len(value)} values (see results.json)"
        else:
            yield name, _number(value)


def _cell(text):
    return str(text).replace("\n", " ").replace("|", "/")


def _table(header, rows):
    """An RST list-table."""
    out = [".. list-table::", "   :header-rows: 1", ""]
    for row in [header, *rows]:
        out.append(f"   * - {_cell(row[0])}")
        out += [f"     - {_cell(c)}" for c in row[1:]]
    return [*out, ""]


def _rst_text(text):
    """The report's inline marks in RST: ```code``` becomes a literal; *emphasis* stays."""
    return re.sub(r"(?<!`)`([^`]+)`(?!`)", r"``\1``", " ".join(str(text).split()))


def _quantity(row):
    unit = f" {row['unit']}" if row.get("unit") else ""
    return [row["quantity"], row["paper"], _number(row["ours_paper"]) + unit,
            _number(row["ours_better"]) + unit, row.get("procedure", "")]


def reproduced_page(results, figures_dir):
    """The text of "the paper reproduced" from a parsed ``results.json``.

    ``figures_dir`` is where the page's figures are, relative to the page.
    An experiment's ``paragraph`` and its figures' ``captions`` are shown
    when ``results.json`` has them.
    """
    exps = results["experiments"]
    n_ok = sum(e["status"] == "ok" for e in exps)
    lines = [
        "The paper reproduced",
        "====================",
        "",
        "This page is written when the documentation is built, from the ``results.json`` "
        "that ``condyle reproduce`` wrote (``make docs`` runs it when there is none, or "
        "when condyle's sources have changed since). Its numbers are that run's. "
        f"{n_ok} of {len(exps)} experiments ran; the run took "
        f"{float(results['seconds']):.0f} s.",
        "",
        "To make the same report yourself, with its full text and self-contained HTML:",
        "",
        ".. code-block:: sh",
        "",
        "   condyle reproduce --data ../shared/data -o report",
        "",
        "Experiments",
        "-----------",
        "",
    ]
    lines += _table(["experiment", "what", "status", "seconds"],
                    [[f"``{e['name']}``", e["title"],
                      e["status"] + (f": {e['reason']}" if e["reason"] else ""),
                      f"{float(e['seconds']):.1f}"] for e in exps])
    for e in exps:
        title = e["title"]
        lines += [title, "-" * len(title), ""]
        if e["status"] != "ok":
            lines += [f"*{e['status']}*: {e['reason'] or 'no reason given'}.", ""]
            continue
        if e.get("paragraph"):
            lines += [_rst_text(e["paragraph"]), ""]
        if e["rows"]:
            lines += _table(["quantity", "paper (as printed)", "condyle, paper's procedure",
                             "condyle, better", "procedures (paper's / better)"],
                            [_quantity(r) for r in e["rows"]])
        captions = e.get("captions") or [""] * len(e["figures"])
        for name, caption in zip(e["figures"], captions, strict=False):
            if Path(name).suffix.lower() in (".png", ".gif", ".svg"):
                text = f"``{name}``" + (f": {_rst_text(caption)}" if caption else "")
                lines += [f".. figure:: {figures_dir}/{name}", "   :width: 100%", "",
                          f"   {text}", ""]
        flat = list(_flatten(e["numbers"]))
        if flat:
            lines += [".. rubric:: Numbers in results.json", ""]
            lines += _table(["key", "value"], [[f"``{k}``", v] for k, v in flat])
    return "\n".join(lines) + "\n"


# ---------------------------------------------------------------------- quoted numbers
def numbers_module():
    """``docs/render_numbers.py``, which renders the numbers the README and the guides quote."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("render_numbers", DOCS / "render_numbers.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules.setdefault("render_numbers", module)
    spec.loader.exec_module(module)
    return module


def stale_quoted_numbers(run, committed=None):
    """Regions whose committed numbers differ from those of the reproduction ``run``.

    Returns ``(stale, unchecked)``: the names of regions that render differently
    from ``run`` than from the committed ``docs/numbers/results.json``, and of
    those ``run`` cannot render (an experiment skipped for want of its recording).
    """
    numbers = numbers_module()
    committed = numbers.load_results() if committed is None else committed
    stale, unchecked = [], []
    for name in numbers.FROM_RESULTS:
        try:
            fresh = numbers.render_region(name, "rst", run, {})
        except numbers.NumbersError:
            unchecked.append(name)
            continue
        if fresh != numbers.render_region(name, "rst", committed, {}):
            stale.append(name)
    return stale, unchecked


def check_quoted_numbers(run):
    from sphinx.util import logging

    log = logging.getLogger(__name__)
    stale, unchecked = stale_quoted_numbers(run)
    if unchecked:
        log.info("condyle docs: quoted numbers not checked (their experiments did not run): "
                 + ", ".join(unchecked))
    if stale:
        log.warning("the numbers the README and the guides quote (docs/numbers/results.json) "
                    "differ from this build's reproduction in: %s; run `make numbers` to "
                    "record a new run and render them", ", ".join(stale))


# ---------------------------------------------------------------------- Sphinx hooks
def _write(path, text):
    path.parent.mkdir(parents=True, exist_ok=True)
    # Unchanged pages keep their time stamp, so Sphinx does not rebuild them.
    if not path.is_file() or path.read_text(encoding="utf-8") != text:
        path.write_text(text, encoding="utf-8")


def generate(app=None, config=None):
    """Write every generated page and figure into ``_generated``."""
    # autosummary writes the API's stubs afresh; an old stub of a module since removed
    # would still be read (and fail to import), so none is kept.
    shutil.rmtree(GENERATED / "api", ignore_errors=True)
    _write(GENERATED / "api.rst", api_page(public_modules()))
    draw_model_figures(GENERATED / "figures")
    results = find_results()
    figures = GENERATED / "reproduced"
    figures.mkdir(parents=True, exist_ok=True)
    parsed = json.loads(results.read_text(encoding="utf-8"))
    check_quoted_numbers(parsed)
    for e in parsed["experiments"]:
        for name in e["figures"]:
            if (results.parent / name).is_file():
                shutil.copy2(results.parent / name, figures / name)
    _write(GENERATED / "reproduced.rst", reproduced_page(parsed, "reproduced"))


def setup(app):
    # At config-inited, before Sphinx lists the source files: autosummary then finds
    # api.rst among them and makes its stubs at builder-inited.
    app.connect("config-inited", generate)
    return {"version": "1", "parallel_read_safe": True, "parallel_write_safe": True}
