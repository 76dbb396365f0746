"""footms.io.xml_text against the standard library's xml.sax.saxutils (the reference semantics)."""
from __future__ import annotations

from xml.sax import saxutils

import pytest

from footms.io.xml_text import escape, quoteattr

CASES = ["plain", "a&b<c>d", "say \"hi\"", "it's", "both \" and '", "tab\tnew\nline\r", "", "&amp;"]


@pytest.mark.parametrize("text", CASES)
def test_escape_and_quoteattr_equal_saxutils(text):
    assert escape(text) == saxutils.escape(text)
    assert quoteattr(text) == saxutils.quoteattr(text)
