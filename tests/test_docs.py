"""The documentation: its examples run, its numbers are checked, its generated pages follow
the code.

Every ``>>>`` example of a page under ``docs/`` runs here as a doctest, in a
fresh folder laid out as a user's would be (the recordings at
``../shared/data``), so the numbers the pages print are the ones the code gives.
A number in a page's prose (outside its examples) must also appear in one of
its examples' outputs, so no number can sit in the text unchecked.
"""

from __future__ import annotations

import doctest
import json
import re
import tempfile

import pytest

from helpers.paths import REPO
from helpers.scripts import load_script

DOCS = REPO / "docs"
#: The pages written by hand (the generated ones live in docs/_generated).
PAGES = sorted(p for p in DOCS.rglob("*.rst")
               if not {"_generated", "_build", "_templates"} & set(p.relative_to(DOCS).parts))
#: Pages whose examples read the paper's recordings.
NEEDS_DATA = {"guides/fit-joint.rst", "guides/fit-finger.rst", "guides/track.rst",
              "guides/read.rst", "guides/batch.rst"}
FLAGS = doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE
#: A decimal number in prose: "0.0244", "81.7", "-7.7" (integers are counts, years and
#: equation numbers; they are not checked).
DECIMAL = re.compile(r"(?<![\w.])-?\d+\.\d+(?!\w|\.\d)")
#: Inline code in prose (``theta1_deg``, ``python>=3.10``): names, not quoted results.
LITERAL = re.compile(r"``[^`]+``")


def _extension():
    return load_script("condyle_docs", DOCS / "_ext" / "condyle_docs.py")


def _name(page):
    return page.relative_to(DOCS).as_posix()


def test_the_site_has_every_page_the_issue_asks_for():
    names = {_name(p) for p in PAGES}
    for page in ("index.rst", "getting-started.rst", "model.rst", "cli.rst",
                 "guides/simulate.rst", "guides/ik.rst", "guides/fit-joint.rst",
                 "guides/fit-finger.rst", "guides/track.rst", "guides/read.rst",
                 "guides/reproduce.rst", "guides/hand.rst", "guides/export.rst",
                 "guides/batch.rst", "performance.rst", "architecture.rst"):
        assert page in names


@pytest.mark.parametrize("page", PAGES, ids=_name)
def test_page_examples_run(page, tmp_path, monkeypatch, request):
    """Each page's examples, run in a folder whose ``../shared/data`` holds the recordings."""
    if _name(page) in NEEDS_DATA:
        data = request.getfixturevalue("data_dir")
        (tmp_path / "shared").mkdir()
        (tmp_path / "shared" / "data").symlink_to(data, target_is_directory=True)
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    text = page.read_text(encoding="utf-8")
    test = doctest.DocTestParser().get_doctest(text, {}, _name(page), str(page), 0)
    runner = doctest.DocTestRunner(optionflags=FLAGS)
    report = []
    runner.run(test, out=report.append)
    result = runner.summarize(verbose=False)
    assert result.failed == 0, "".join(report)


def _prose_and_examples(text):
    """(prose, example text) of an RST page: ``>>>``/``...`` lines and their outputs are
    examples; code blocks and rendered regions (``.. numbers: NAME``, checked against their
    recorded runs in test_readme.py) are neither."""
    text = _extension().numbers_module().REGION.sub("", text)
    prose, examples = [], []
    in_example = in_code = False
    for line in text.splitlines():
        stripped = line.strip()
        if stripped.startswith((">>>", "...")) or (in_example and stripped):
            in_example = True
            examples.append(line)
            continue
        in_example = False
        if stripped.startswith(".. code-block::") or stripped.endswith("::"):
            in_code = True
            continue
        if in_code and (not stripped or line.startswith(" ")):
            continue
        in_code = False
        prose.append(LITERAL.sub("", line))
    return "\n".join(prose), "\n".join(examples)


@pytest.mark.parametrize("page", PAGES, ids=_name)
def test_every_decimal_number_in_the_prose_is_printed_by_an_example(page):
    prose, examples = _prose_and_examples(page.read_text(encoding="utf-8"))
    shown = set(DECIMAL.findall(examples))
    unchecked = sorted(set(DECIMAL.findall(prose)) - shown)
    assert not unchecked, f"{_name(page)}: numbers no example prints: {unchecked}"


def test_the_prose_check_catches_an_unchecked_number():
    prose, examples = _prose_and_examples(
        "The MSE is 0.0244.\n\n>>> print(0.0196)\n0.0196\n\n.. code-block:: sh\n\n   x 1.5\n")
    assert DECIMAL.findall(prose) == ["0.0244"]
    assert DECIMAL.findall(examples) == ["0.0196", "0.0196"]


@pytest.mark.parametrize("page", PAGES, ids=_name)
def test_pages_cite_nothing_outside_the_repository(page):
    text = page.read_text(encoding="utf-8")
    # Files beside the repository, and this checkout's own absolute folders.
    outside = (str(REPO.parent) + "/", tempfile.gettempdir() + "/")
    for word in ("MODEL.md", "ARCHITECTURE.md", *outside):
        assert word not in text, f"{_name(page)} mentions {word}"


# ---------------------------------------------------------------------- generated pages
def test_the_api_reference_lists_every_public_module():
    ext = _extension()
    modules = ext.public_modules()
    for name in ("condyle", "condyle.ik", "condyle.fit", "condyle.io", "condyle.track",
                 "condyle.trajectories", "condyle.workspace", "condyle.plot", "condyle.cli"):
        assert name in modules
    on_disk = {".".join(p.relative_to(REPO / "src").with_suffix("").parts)
               for p in (REPO / "src" / "condyle").rglob("*.py")}
    on_disk = {n.removesuffix(".__init__") for n in on_disk}
    public = {n for n in on_disk if not any(part.startswith("_") for part in n.split("."))}
    assert set(modules) == public
    page = ext.api_page(modules)
    assert all(f"   {name}\n" in page for name in modules)


def _results(status="ok"):
    return {
        "success": status != "failed", "seconds": 12.5, "data_dir": None,
        "experiments": [
            {"name": "dip", "title": "The DIP joint (Fig. 10)", "status": status,
             "reason": "" if status == "ok" else "Data1.mat is absent", "seconds": 1.25,
             "rows": [{"quantity": "MSE of the ellipse", "paper": "0.0196",
                       "ours_paper": 0.019634, "ours_better": 0.01777, "unit": "",
                       "procedure": "paper / metric"}],
             "numbers": {"circle": {"mse": 0.0243871, "axes": [37.15, 37.15]},
                         "xy": list(range(20)), "ok": True},
             "figures": ["dip_fit.png"]},
        ],
    }


def test_the_reproduced_page_shows_each_row_figure_and_number():
    page = _extension().reproduced_page(_results(), "reproduced")
    assert "1 of 1 experiments ran" in page
    assert "MSE of the ellipse" in page and "0.01963" in page and "0.01777" in page
    assert ".. figure:: reproduced/dip_fit.png" in page
    assert "``circle.mse``" in page and "0.02439" in page
    assert "``xy``" in page and "20 values" in page


def test_the_reproduced_page_shows_paragraphs_and_captions_when_given():
    results = _results()
    results["experiments"][0].update(paragraph="The `paper` fit, *twice*.",
                                     captions=["The DIP fit."])
    page = _extension().reproduced_page(results, "reproduced")
    assert "The ``paper`` fit, *twice*." in page
    assert "   ``dip_fit.png``: The DIP fit." in page


def test_the_reproduced_page_says_why_an_experiment_did_not_run():
    page = _extension().reproduced_page(_results("skipped"), "reproduced")
    assert "*skipped*: Data1.mat is absent." in page
    assert "0 of 1 experiments ran" in page and ".. figure::" not in page


def test_a_missing_results_file_runs_the_reproduction_once_per_source(tmp_path, monkeypatch):
    ext = _extension()
    monkeypatch.setattr(ext, "REPRODUCE_DIR", tmp_path / "reproduce")
    runs = []

    def fake_run(data, out):
        runs.append(out)
        out.mkdir(parents=True)
        (out / "results.json").write_text(json.dumps(_results()))

    path = ext.find_results(env={}, run=fake_run)
    assert path == tmp_path / "reproduce" / "results.json" and len(runs) == 1
    assert ext.find_results(env={}, run=fake_run) == path and len(runs) == 1  # reused
    monkeypatch.setattr(ext, "source_hash", lambda: "changed sources")
    ext.find_results(env={}, run=fake_run)
    assert len(runs) == 2  # the code changed: run again


def test_a_named_results_file_is_used_or_refused(tmp_path):
    ext = _extension()
    given = tmp_path / "results.json"
    given.write_text("{}")
    assert ext.find_results(env={"CONDYLE_RESULTS": str(given)}) == given
    with pytest.raises(FileNotFoundError, match="CONDYLE_RESULTS=.*no such file"):
        ext.find_results(env={"CONDYLE_RESULTS": str(tmp_path / "missing.json")})


def test_the_cli_page_is_generated_from_the_parser():
    text = (DOCS / "cli.rst").read_text(encoding="utf-8")
    assert ":module: condyle.cli" in text and ":func: build_parser" in text


def test_the_reproduced_page_from_a_real_run(tmp_path):
    from condyle.report import reproduce

    report = reproduce(None, tmp_path, experiments=["model", "dip"])
    results = json.loads(report.paths["json"].read_text(encoding="utf-8"))
    page = _extension().reproduced_page(results, "reproduced")
    assert "1 of 2 experiments ran" in page
    assert ".. figure:: reproduced/joint_elliptic_vs_circular.png" in page
    assert "``fk_check_max_error_mm``" in page
    assert "*skipped*:" in page  # dip, without the recordings


def test_the_model_page_figures_are_drawn(tmp_path):
    _extension().draw_model_figures(tmp_path)
    from PIL import Image

    for name in ("joint.png", "finger.png"):
        with Image.open(tmp_path / name) as im:
            assert im.format == "PNG" and min(im.size) > 300


def test_each_re_exported_object_has_one_home():
    """``condyle.Hand`` is also ``condyle.hand.Hand`` and ``condyle.hand.model.Hand``: one
    indexed entry (the shortest path), the others shown without an index entry."""
    ext = _extension()
    homes = ext.api_homes()
    assert homes["condyle.hand.model.Hand"] == homes["condyle.hand.Hand"] == "condyle.Hand"
    assert homes["condyle.finger.Finger"] == "condyle.Finger"
    assert homes["condyle.fit.planar.fit_ellipse"] == "condyle.fit.fit_ellipse"
    assert not set(homes.values()) & set(homes)  # a home is never itself re-directed
    for template in ("class.rst", "base.rst"):
        text = (DOCS / "_templates" / "autosummary" / template).read_text(encoding="utf-8")
        assert "homes.get(fullname)" in text and ":no-index:" in text


def test_a_home_prefers_the_shortest_path_then_the_defining_module(tmp_path, monkeypatch):
    ext = _extension()
    pkg = tmp_path / "pkgdemo"
    (pkg / "inner").mkdir(parents=True)
    (pkg / "inner" / "deep.py").write_text("__all__ = ['f']\ndef f():\n    pass\n")
    (pkg / "inner" / "__init__.py").write_text("from .deep import f\n__all__ = ['f']\n")
    (pkg / "other.py").write_text("from .inner.deep import f\n__all__ = ['f']\n")
    (pkg / "__init__.py").write_text("")
    monkeypatch.syspath_prepend(str(tmp_path))
    homes = ext.api_homes(["pkgdemo.inner", "pkgdemo.inner.deep", "pkgdemo.other"])
    # pkgdemo.other.f and pkgdemo.inner.f are equally short: the defining module's parent wins
    assert homes == {"pkgdemo.inner.deep.f": "pkgdemo.inner.f",
                     "pkgdemo.other.f": "pkgdemo.inner.f"}


def _sidebar():
    return load_script("condyle_sidebar", DOCS / "_ext" / "condyle_sidebar.py")


def test_the_sidebar_tree_stops_at_the_modules():
    """The theme's ``toctree()`` call (the whole tree, ``maxdepth=-1``) is limited to
    SIDEBAR_DEPTH levels; a shallower call keeps its own depth."""
    ext = _sidebar()
    calls = []
    context = {"toctree": lambda **kwargs: calls.append(kwargs) or "<ul></ul>"}
    ext.shallow_sidebar(None, "index", "page.html", context, None)
    assert context["toctree"](collapse=False, maxdepth=-1, titles_only=True) == "<ul></ul>"
    assert context["toctree"](maxdepth=1) == "<ul></ul>"
    assert [c["maxdepth"] for c in calls] == [ext.SIDEBAR_DEPTH, 1]
    assert calls[0]["collapse"] is False and calls[0]["titles_only"] is True
    empty = {}
    ext.shallow_sidebar(None, "index", "page.html", empty, None)  # a page without a tree
    assert empty == {}


#: A site's toctree: the root, the API index, two modules, their members' pages.
TREE = {"index": ["guide", "api/index"], "api/index": ["api/m", "api/n"],
        "api/m": ["api/m.f", "api/m.g"], "api/n": ["api/n.h"]}


def test_a_sidebar_is_keyed_on_what_marks_it():
    ext = _sidebar()
    parents = ext.toctree_parents(TREE)
    key = lambda page, folder="api": ext.sidebar_key(parents, "index", page, folder)  # noqa: E731
    # members of one module (cut from the tree at SIDEBAR_DEPTH) share one sidebar ...
    assert key("api/m.f") == key("api/m.g") == ("api", ("api/m", "api/index", "index"))
    # ... but not with another module's members, nor with the module itself
    assert key("api/n.h") != key("api/m.f")
    assert key("api/m") == ("api", "api/m") and key("guide", "") == ("", "guide")
    assert key("index", "") == ("", "index")
    # links are relative to the page's folder; a page outside the tree is marked nowhere
    assert key("api/m.f", "other") != key("api/m.f")
    assert key("search", "") == key("genindex", "") == ("", None)
    # a page two toctrees list, or a cycle, is drawn for itself
    assert ext.sidebar_key(ext.toctree_parents({**TREE, "guide": ["api/m.f"]}),
                           "index", "api/m.f", "api") is None
    assert ext.sidebar_key(ext.toctree_parents({"a": ["b"], "b": ["a"]}),
                           "index", "a", "") is None


def _site(includes):
    """A stand-in for Sphinx's application: each page's table of contents is its title
    and, for a page that lists others, a toctree."""
    from types import SimpleNamespace

    pytest.importorskip("sphinx", reason="the docs extra (pip install -e '.[docs]')")
    from docutils import nodes
    from sphinx import addnodes

    tocs = {}
    for page in {"index", *includes, *(c for cs in includes.values() for c in cs)}:
        item = nodes.list_item("", nodes.paragraph("", page))
        if page in includes:
            item += addnodes.toctree(entries=[(None, c) for c in includes[page]])
        tocs[page] = nodes.bullet_list("", item)
    env = SimpleNamespace(toctree_includes=includes, tocs=tocs,
                          config=SimpleNamespace(root_doc="index"))
    return SimpleNamespace(env=env, builder=SimpleNamespace(get_target_uri=lambda d: d + ".html"))


def test_a_drawn_sidebar_is_reused_for_a_page_of_the_same_key():
    ext = _sidebar()
    app = _site(dict(TREE))
    drawn = []

    def page(name, **kwargs):
        def toctree(**kwargs):
            # what Sphinx would walk: the pages whose toctrees are left
            walked = sorted(p for p, toc in app.env.tocs.items() if "toctree" in toc.pformat())
            drawn.append((name, walked))
            return f"<ul>{name}</ul>"

        context = {"toctree": toctree}
        ext.shallow_sidebar(app, name, "page.html", context, None)
        return context["toctree"](**(kwargs or {"maxdepth": -1, "titles_only": True}))

    assert page("api/m.f") == page("api/m.g") == "<ul>api/m.f</ul>"
    assert page("api/m") == "<ul>api/m</ul>" and page("api/n.h") == "<ul>api/n.h</ul>"
    # one drawing each; the modules' toctrees hidden from it but the page's own module's
    assert drawn == [("api/m.f", ["api/index", "api/m", "index"]),
                     ("api/m", ["api/index", "api/m", "index"]),
                     ("api/n.h", ["api/index", "api/n", "index"])]
    assert all("toctree" in app.env.tocs[p].pformat() for p in ("api/m", "api/n"))
    # another call's arguments, and another build's tree, are drawn afresh
    assert page("api/m.g", maxdepth=1) == "<ul>api/m.g</ul>"
    app.env.toctree_includes = dict(TREE)
    assert page("api/m.g") == "<ul>api/m.g</ul>"
    assert len(drawn) == 5


#: The pages of a small site with furo: the root, a guide, the API index, two modules and
#: their members, a member with sections of its own, in two folders.
SITE = {
    "index": "Home\n====\n\n.. toctree::\n   :caption: Start\n\n   guide\n\n"
             ".. toctree::\n   :caption: Reference\n\n   api/index\n",
    "guide": "Guide\n=====\n\nA section\n---------\n\ntext\n",
    "api/index": "API\n===\n\n.. toctree::\n\n   m\n   n\n",
    "api/m": "m\n=\n\n.. toctree::\n   :hidden:\n\n   m.f\n   m.g\n",
    "api/n": "n\n=\n\n.. toctree::\n\n   n.h\n",
    "api/m.f": "m.f\n===\n\nOne\n---\n\ntext\n",
    "api/m.g": "m.g\n===\n",
    "api/n.h": "n.h\n===\n",
}


@pytest.mark.slow
def test_the_drawn_sidebars_are_sphinx_and_furos_own(tmp_path):
    """A site built with condyle_sidebar has the same HTML, byte for byte, as one whose
    sidebar Sphinx draws for each page (cut to the same depth)."""
    import subprocess
    import sys

    pytest.importorskip("furo", reason="the docs extra (pip install -e '.[docs]')")
    plain = ("import condyle_sidebar\n\ndef setup(app):\n    app.connect('html-page-context', "
             "lambda app, *page: condyle_sidebar.shallow_sidebar(None, *page), priority=400)\n")
    pages = {}
    for ext in ("condyle_sidebar", "plain_sidebar"):
        src = tmp_path / ext
        for name, text in SITE.items():
            (src / name).parent.mkdir(parents=True, exist_ok=True)
            (src / f"{name}.rst").write_text(text, encoding="utf-8")
        (src / "plain_sidebar.py").write_text(plain, encoding="utf-8")
        (src / "conf.py").write_text(
            f"import sys\nsys.path[:0] = [{str(src)!r}, {str(DOCS / '_ext')!r}]\n"
            f"project = 'site'\nhtml_theme = 'furo'\nextensions = [{ext!r}]\n",
            encoding="utf-8")
        out = tmp_path / f"{ext}-html"
        subprocess.run([sys.executable, "-m", "sphinx", "-q", "-W", "-b", "html", str(src),
                        str(out)], check=True)
        pages[ext] = {p.relative_to(out).as_posix(): p.read_text(encoding="utf-8")
                      for p in out.rglob("*.html")}
    assert set(pages["condyle_sidebar"]) >= {f"{name}.html" for name in SITE}
    assert pages["condyle_sidebar"] == pages["plain_sidebar"]
    member = pages["condyle_sidebar"]["api/m.f.html"]
    assert 'class="toctree-l2 current current-page"' in member  # its module, marked
    assert "m.f.html" not in member.split("sidebar-tree")[1].split("</nav>")[0]  # cut
