"""The app served for real (uvicorn on 127.0.0.1, a free port, in a thread), for tests."""

from __future__ import annotations

import socket
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager

import uvicorn
from starlette.types import ASGIApp


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port: int = s.getsockname()[1]
        return port


def start_server(app: ASGIApp) -> tuple[str, Callable[[], None]]:
    """Run `app` on a free port; returns its URL and a function that stops it."""
    port = _free_port()
    server = uvicorn.Server(
        # proxy_headers=False as `python -m app` runs it: forwarded headers are the app's
        # business (`trusted_proxies`), not believed from any local process.
        uvicorn.Config(
            app,
            host="127.0.0.1",
            port=port,
            log_level="warning",
            access_log=False,
            proxy_headers=False,
        )
    )
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    for _ in range(200):
        if server.started:
            break
        time.sleep(0.05)
    else:
        raise RuntimeError("the test server did not start")

    def stop() -> None:
        server.should_exit = True
        thread.join(timeout=10)

    return f"http://127.0.0.1:{port}", stop


@contextmanager
def serving(app: ASGIApp) -> Iterator[str]:
    """`app` served while the block runs; yields its URL."""
    url, stop = start_server(app)
    try:
        yield url
    finally:
        stop()
