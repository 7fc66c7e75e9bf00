"""Writing an exported XML document: the tree indented, the file whole or not at all.

Both XML exporters (:mod:`condyle.export.mjcf`, :mod:`condyle.export.osim`) and the
OpenSim setups (:mod:`condyle.export.opensim_ik`, :mod:`condyle.export.opensim_scale`)
write through :func:`write_xml`, so that none of them imports another for it; the two
formats write their numbers with :func:`xml_numbers`; the OpenSim model and setups build
their documents with :func:`setup_element` and stamp them with :data:`DOCUMENT_VERSION`
(:mod:`condyle.export.opensim_ik` re-exports both).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from .._typing import ArrayLike
from ..tables import atomic_write

__all__ = ["DOCUMENT_VERSION", "setup_element", "write_xml", "xml_numbers"]

#: The OpenSim document version written (OpenSim 4.6, the version the tests load it with).
DOCUMENT_VERSION = "40600"


def setup_element(parent, tag, text=None, **attrs):
    """A child element of an OpenSim setup document, with its text."""
    el = ET.SubElement(parent, tag, **attrs)
    if text is not None:
        el.text = text
    return el


def write_xml(path: str | Path, root: ET.Element, *, declaration: bool = True) -> None:
    """Write an XML tree, indented, whole or not at all: with the XML declaration an
    OpenSim file starts with, unless ``declaration`` is False (MJCF's has none)."""
    ET.indent(root)
    with atomic_write(Path(path)) as fh:
        if declaration:
            fh.write('<?xml version="1.0" encoding="UTF-8" ?>\n')
        fh.write(ET.tostring(root, encoding="unicode"))
        fh.write("\n")


def xml_numbers(values: ArrayLike) -> str:
    """The text of numbers in an XML attribute or element, as MJCF and OpenSim read them.

    Parameters
    ----------
    values : float or array_like, shape (n,)
        The numbers, in the file's units.

    Returns
    -------
    str
        Each number's ``repr`` (exact: it reads back to the same float), space-separated.

    Examples
    --------
    >>> xml_numbers([0.1, 2, -3e-20])
    '0.1 2.0 -3e-20'
    """
    return " ".join(repr(float(v)) for v in np.atleast_1d(values))
