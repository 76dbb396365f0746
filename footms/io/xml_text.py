"""XML text and attribute quoting for the .xml files footms writes (ExternalLoads, actuator sets).

The semantics of :func:`xml.sax.saxutils.escape` and :func:`~xml.sax.saxutils.quoteattr`, without
importing :mod:`xml.sax.saxutils`, which imports :mod:`urllib.request` and :mod:`http.client`
(about 30 ms of every command's start-up).
"""
from __future__ import annotations

__all__ = ["escape", "quoteattr"]


def escape(data: str) -> str:
    """``&``, ``<`` and ``>`` as entities: character data of an element."""
    return data.replace("&", "&amp;").replace(">", "&gt;").replace("<", "&lt;")


def quoteattr(data: str) -> str:
    """An attribute value with its quotes: escaped, newline/CR/tab as character references, in
    double quotes unless it contains ``"`` and no ``'`` (then in single quotes; with both, ``"``
    becomes ``&quot;``)."""
    data = escape(data).replace("\n", "&#10;").replace("\r", "&#13;").replace("\t", "&#9;")
    if '"' in data:
        if "'" in data:
            return '"' + data.replace('"', "&quot;") + '"'
        return "'" + data + "'"
    return '"' + data + '"'
