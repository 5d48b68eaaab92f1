"""A throwaway, local-only `ViserServer` to record one scene into.

viser records scenes only through a running server. Each recording gets its own server on
127.0.0.1 and an OS-chosen free port, stopped (thread joined, port released) when the block
ends, even on error; nothing is shared between recordings, so several can run in one process,
one after another or in different threads.
"""

from __future__ import annotations

import threading
from collections.abc import Iterator
from contextlib import contextmanager

import rich
import viser

_quiet_lock = threading.Lock()
_quiet_depth = 0
_saved_quiet = False


@contextmanager
def _rich_quiet() -> Iterator[None]:
    """Silence rich's console: viser prints a banner on start and a line on stop, whatever
    `verbose` says, and a web server recording many demonstrations should not log them.

    Only rich's own console is affected (not `print` or logging), and the previous setting is
    restored when the last overlapping recording leaves.
    """
    global _quiet_depth, _saved_quiet
    console = rich.get_console()
    with _quiet_lock:
        if _quiet_depth == 0:
            _saved_quiet = console.quiet
            console.quiet = True
        _quiet_depth += 1
    try:
        yield
    finally:
        with _quiet_lock:
            _quiet_depth -= 1
            if _quiet_depth == 0:
                console.quiet = _saved_quiet


@contextmanager
def recording_server() -> Iterator[viser.ViserServer]:
    """A fresh server bound to 127.0.0.1 on a free port, stopped on exit."""
    with _rich_quiet():
        server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        yield server
    finally:
        with _rich_quiet():
            server.stop()
