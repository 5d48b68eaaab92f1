"""The browser client that plays recordings: the page that ships, built, inside viser.

Served as a static file, `index.html?playbackPath=<url of a .viser file>` plays that recording
with a play/pause/scrub bar, looping, with no Python server behind it. The page is one
self-contained file (scripts, styles and the zstd decoder inlined), so serving it alone is
enough.
"""

from __future__ import annotations

from pathlib import Path

import viser

from app.errors import ConfigError


def client_index_html() -> Path:
    """Path of the installed viser client page.

    Raises:
        ConfigError: when the installed viser has no built client (e.g. a source checkout
            whose client was never built).
    """
    path = Path(viser.__file__).resolve().parent / "client" / "build" / "index.html"
    if not path.is_file():
        raise ConfigError(
            f"the demonstration viewer needs viser's built browser client, but {path} does not "
            f"exist (viser {viser.__version__}); reinstall viser from PyPI "
            "(python3 -m pip install --force-reinstall viser)"
        )
    return path
