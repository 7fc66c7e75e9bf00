"""The site's tree in every page's sidebar, drawn as few times as it differs.

furo draws the whole toctree on each page. Sphinx builds it by walking every
page of the tree (each member of the API has one), copying each page's table
of contents, then cuts it to the depth asked and marks the branch leading to
the page as current: about 0.2 s a page, which on some 1000 pages was half of
the build. Here the tree is cut to :data:`SIDEBAR_DEPTH` levels, and

* a sidebar already drawn is reused for every page it is the same for
  (:func:`sidebar_key`: all the members of one module, in one folder, have one
  sidebar), and
* while one is drawn, Sphinx is shown the pages at the last level shown (the
  modules) without their toctrees, but for the one leading to the page, so it
  no longer walks the member pages the cut drops.

The HTML is the same, byte for byte, as Sphinx's and furo's own.
"""

from __future__ import annotations

import posixpath

#: Levels of the site's tree in every page's sidebar: the pages, the API reference's modules,
#: not their members (each module's page lists those).
SIDEBAR_DEPTH = 2
#: This build's state: the tree it was computed from, its pages' parents, the last level's
#: pages without their toctrees, and the sidebars drawn (by key and the theme's arguments).
_drawn = {}


def toctree_parents(includes):
    """``{page: the pages whose toctree lists it}`` from Sphinx's ``env.toctree_includes``."""
    parents = {}
    for parent, children in includes.items():
        for child in children:
            parents.setdefault(child, set()).add(parent)
    return parents


def toctree_chain(parents, root, page):
    """The pages above ``page`` in the tree, nearest first, ending at ``root``.

    ``()`` for the root and for a page outside the tree (not listed, or under a
    page that is not); None for a page two toctrees list (or in a cycle).

    Examples
    --------
    >>> parents = toctree_parents({"index": ["api"], "api": ["m"]})
    >>> toctree_chain(parents, "index", "m"), toctree_chain(parents, "index", "search")
    (('api', 'index'), ())
    """
    chain = []
    name = page
    while name != root:
        above = parents.get(name, ())
        if not above:
            return ()
        if len(above) > 1 or {page, *chain} & above:
            return None
        (name,) = above
        chain.append(name)
    return tuple(chain)


def sidebar_key(parents, root, page, folder, depth=SIDEBAR_DEPTH):
    """What the sidebar of ``page`` depends on, or None when that cannot be told.

    The sidebar is the tree cut to ``depth`` levels, its links relative to the
    page's ``folder`` and the branch leading to the page marked current. A page
    deeper than ``depth`` (a module's member) is cut away, so only the entries
    above it are marked: every member of one module in one folder has the same
    sidebar, and a page outside the tree (an index, a highlighted source) has
    that of its folder. A page two toctrees list gets None (drawn for itself).

    Parameters
    ----------
    parents : dict
        :func:`toctree_parents` of the build.
    root : str
        The root page (``index``).
    page, folder : str
        The page's name and the folder of its HTML file.
    depth : int, optional
        The levels the sidebar shows.

    Examples
    --------
    >>> parents = toctree_parents({"index": ["api"], "api": ["m"], "m": ["m.f", "m.g"]})
    >>> sidebar_key(parents, "index", "m.f", "") == sidebar_key(parents, "index", "m.g", "")
    True
    >>> sidebar_key(parents, "index", "m", ""), sidebar_key(parents, "index", "search", "")
    (('', 'm'), ('', None))
    """
    chain = toctree_chain(parents, root, page)
    if chain is None:
        return None
    if not chain and page != root:
        return folder, None
    return folder, page if len(chain) <= depth else chain


def bare_tocs(tocs, parents, root, depth=SIDEBAR_DEPTH):
    """``{page: its table of contents without toctrees}`` for the pages at level ``depth``.

    What their toctrees list is a level deeper than a sidebar of ``depth``
    levels shows, and so is cut from it.
    """
    from sphinx import addnodes

    bare = {}
    for page, toc in tocs.items():
        chain = toctree_chain(parents, root, page)
        if chain and len(chain) == depth and any(toc.findall(addnodes.toctree)):
            copy = toc.deepcopy()
            for node in list(copy.findall(addnodes.toctree)):
                node.parent.remove(node)
            bare[page] = copy
    return bare


def _state(env):
    if _drawn.get("includes") is not env.toctree_includes:
        _drawn.clear()
        _drawn["includes"] = env.toctree_includes
        _drawn["parents"] = toctree_parents(env.toctree_includes)
        _drawn["bare"] = bare_tocs(env.tocs, _drawn["parents"], env.config.root_doc)
    return _drawn


def _draw(env, toctree, kwargs, keep):
    """``toctree(**kwargs)`` with the last level's pages bare, but those in ``keep``."""
    bare = {page: toc for page, toc in _state(env)["bare"].items() if page not in keep}
    tocs = env.tocs
    env.tocs = {**tocs, **bare}
    try:
        return toctree(**kwargs)
    finally:
        env.tocs = tocs


def shallow_sidebar(app, pagename, templatename, context, doctree):
    """Hand the theme a ``toctree()`` that goes :data:`SIDEBAR_DEPTH` levels deep at most.

    With ``app``, a sidebar already drawn for a page of the same
    :func:`sidebar_key` is reused rather than drawn again.
    """
    toctree = context.get("toctree")
    if toctree is None:
        return
    key = keep = None
    if app is not None:
        state = _state(app.env)
        folder = posixpath.dirname(app.builder.get_target_uri(pagename))
        key = sidebar_key(state["parents"], app.env.config.root_doc, pagename, folder)
        chain = toctree_chain(state["parents"], app.env.config.root_doc, pagename)
        keep = None if chain is None else {pagename, *chain}

    def limited(**kwargs):
        depth = int(kwargs.get("maxdepth") or 0)
        kwargs["maxdepth"] = SIDEBAR_DEPTH if depth <= 0 else min(depth, SIDEBAR_DEPTH)
        if keep is None:
            return toctree(**kwargs)
        if key is None:
            return _draw(app.env, toctree, kwargs, keep)
        drawn = (key, tuple(sorted(kwargs.items())))
        if drawn not in _drawn:
            _drawn[drawn] = _draw(app.env, toctree, kwargs, keep)
        return _drawn[drawn]

    context["toctree"] = limited


def setup(app):
    # Before the theme's own handler (furo's, at the default 500), which calls toctree().
    app.connect("html-page-context", shallow_sidebar, priority=400)
    return {"version": "1", "parallel_read_safe": True, "parallel_write_safe": True}
