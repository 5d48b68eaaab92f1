"""Caddy, the TLS reverse proxy of the production guide, run from its own file
(`docs/deploy/Caddyfile`) in front of study servers on the loopback: for the load benchmark
through a balancer (`analysis.bench_server --instances N`) and the tests of the proxy.

Caddy issues its certificate from its internal authority (`tls internal`) into a folder of the
caller's own; clients trust that authority's root and nothing else. Debian's `caddy` package is
installed by scripts/test.sh.
"""

from __future__ import annotations

import os
import shutil
import ssl
import subprocess
import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import IO

import httpx

from analysis._cli import free_port

REPO = Path(__file__).resolve().parents[1]
CADDYFILE = REPO / "docs" / "deploy" / "Caddyfile"


class Caddy:
    """A running Caddy: `url` (https://127.0.0.1:PORT), `http_url` (its redirecting port)."""

    def __init__(self, folder: Path, port: int) -> None:
        self.folder = folder
        self.port = port
        self.url = f"https://127.0.0.1:{port}"
        self.http_port = free_port()
        self.http_url = f"http://127.0.0.1:{self.http_port}"
        self.proc: subprocess.Popen[bytes] | None = None
        self.log: IO[bytes] | None = None

    @property
    def root_certificate(self) -> Path:
        """The internal authority's root, which signed the site's certificate."""
        return self.folder / "data" / "caddy" / "pki" / "authorities" / "local" / "root.crt"

    def ssl_context(self) -> ssl.SSLContext:
        """A client's TLS context that trusts Caddy's root only (and checks the address)."""
        return ssl.create_default_context(cafile=str(self.root_certificate))

    def client(self, source: str = "127.0.0.1", **kwargs: object) -> httpx.Client:
        """A client that trusts only Caddy's root and connects from `source` (any 127.x.y.z
        is this machine: a different source is a different client to the proxy)."""
        transport = httpx.HTTPTransport(verify=self.ssl_context(), local_address=source)
        return httpx.Client(base_url=self.url, transport=transport, timeout=60, **kwargs)  # type: ignore[arg-type]

    def start(self, upstreams: Sequence[str], timeout: float = 60.0) -> Caddy:
        """Start Caddy in front of `upstreams` (host:port each); wait until it serves."""
        caddy = shutil.which("caddy")
        if caddy is None:
            raise RuntimeError("no `caddy` on PATH: scripts/test.sh installs Debian's caddy")
        self.folder.mkdir(parents=True, exist_ok=True)
        env = {
            **os.environ,
            "XDG_DATA_HOME": str(self.folder / "data"),
            "XDG_CONFIG_HOME": str(self.folder / "config"),
            "CALIBRATE_SITE": f"127.0.0.1:{self.port}",
            "CALIBRATE_TLS": "internal",
            "CALIBRATE_UPSTREAMS": " ".join(upstreams),
            "CALIBRATE_CADDY_BIND": "127.0.0.1",
            "CALIBRATE_CADDY_HTTP_PORT": str(self.http_port),
            "CALIBRATE_CADDY_ADMIN": f"127.0.0.1:{free_port()}",
        }
        self.log = (self.folder / "caddy.log").open("ab")
        self.proc = subprocess.Popen(
            [caddy, "run", "--adapter", "caddyfile", "--config", str(CADDYFILE)],
            env=env,
            stdout=self.log,
            stderr=subprocess.STDOUT,
        )
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                raise RuntimeError(f"caddy stopped: {self.log_text()[-2000:]}")
            if self.root_certificate.is_file():
                try:
                    with self.client() as c:
                        if c.get("/healthz").status_code == 200:
                            return self
                except (httpx.HTTPError, ssl.SSLError):
                    pass
            time.sleep(0.2)
        raise RuntimeError(f"caddy did not serve in time: {self.log_text()[-2000:]}")

    def log_text(self) -> str:
        return (self.folder / "caddy.log").read_text(errors="replace")

    def stop(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        if self.log is not None:
            self.log.close()
            self.log = None


@contextmanager
def caddy_in_front(
    folder: Path, upstreams: Sequence[str], port: int | None = None
) -> Iterator[Caddy]:
    """Caddy on 127.0.0.1:`port` (a free one if None) in front of `upstreams` for the block."""
    proxy = Caddy(folder, port or free_port())
    try:
        yield proxy.start(upstreams)
    finally:
        proxy.stop()
