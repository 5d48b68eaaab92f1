"""The browser's page registry has one module for every page kind the server sends, no other.

The server sends a page's kind as `PageOut.kind`: a kind of `app.study.pages.registry.PAGES`,
or the key of a terminal page (declined, refused browser). `static/js/pages/registry.js`
imports `./<kind>.js` for each and lists it in `PAGE_KINDS`; main.js shows a page only
through it, so a kind missing there is a page no participant could see.
"""

from __future__ import annotations

import re
from pathlib import Path

from app.study.pages.registry import PAGES
from app.study.state import TERMINAL_KEYS

PAGES_JS = Path(__file__).resolve().parents[2] / "static" / "js" / "pages"


def registry() -> tuple[dict[str, str], list[str]]:
    """The registry's imports (name -> module file) and the names it lists in PAGE_KINDS."""
    text = (PAGES_JS / "registry.js").read_text()
    imports = dict(re.findall(r'^import \* as (\w+) from "\./([\w.]+)";$', text, re.M))
    listed = re.search(r"^const PAGE_KINDS = \{\n(.*?)^\};", text, re.M | re.S)
    assert listed is not None, "registry.js has no PAGE_KINDS object"
    names = re.findall(r"^  (\w+),$", listed.group(1), re.M)
    return imports, names


def test_every_page_kind_the_server_sends_has_its_module_in_the_registry() -> None:
    imports, names = registry()
    assert sorted(names) == sorted({*PAGES, *TERMINAL_KEYS})
    assert {name: imports.get(name) for name in names} == {name: f"{name}.js" for name in names}


def test_every_page_module_is_registered_and_renders() -> None:
    _, names = registry()
    modules = {p.name for p in PAGES_JS.glob("*.js")} - {"registry.js"}
    assert modules == {f"{name}.js" for name in names}
    for name in names:
        text = (PAGES_JS / f"{name}.js").read_text()
        assert re.search(r"^export (function|const) render\b", text, re.M), name
