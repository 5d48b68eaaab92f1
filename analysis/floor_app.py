"""The load benchmark's floor: the least a server on the study server's stack can do per request.

    python -m analysis.floor_app --port P --database-url URL [--workers W]

A FastAPI app served as the study server is (uvicorn with its default event loop and HTTP
parser and access log, `proxy_headers` off, `--workers` processes sharing the port), on an
engine made as the study server makes its own (`app.db.session.make_engine`: the same pool,
SQLite's WAL mode and write locks, PostgreSQL's time-outs), its database work on a worker
thread as the study server's is. Every GET does one indexed read, every POST, PUT, PATCH or
DELETE reads its JSON body and does one indexed insert (one short transaction each); each
answers a small JSON object. `analysis.bench_server --floor` replays its run's requests
against it: the ratio of the two servers' CPU per request says how much the study server does
beyond the stack's own cost.
"""

from __future__ import annotations

import argparse
import os
import sys
from typing import Any

import anyio.to_thread
import uvicorn
from fastapi import FastAPI, HTTPException, Request
from sqlalchemy import Column, Engine, Integer, MetaData, String, Table, insert, select

from app.db.session import make_engine, read_connection

metadata = MetaData()
rows = Table(
    "floor_rows",
    metadata,
    Column("id", Integer, primary_key=True),
    Column("key", String(200), nullable=False, index=True),
    Column("size", Integer, nullable=False),
)
"""One row per write: the path written to, indexed, and the body's size."""

_URL_VARIABLE = "CALIBRATE_FLOOR_DATABASE_URL"


def create_floor_app(engine: Engine) -> FastAPI:
    """The floor app on `engine` (its table made if missing)."""
    metadata.create_all(engine)
    app = FastAPI(openapi_url=None, docs_url=None, redoc_url=None)

    def read(key: str) -> int | None:
        with read_connection(engine) as conn:
            found: int | None = conn.scalar(
                select(rows.c.id).where(rows.c.key == key).order_by(rows.c.id.desc()).limit(1)
            )
            return found

    def write(key: str, size: int) -> int:
        with engine.begin() as conn:
            new: int = conn.execute(
                insert(rows).values(key=key, size=size).returning(rows.c.id)
            ).scalar_one()
            return new

    @app.get("/{path:path}")
    async def get(path: str) -> dict[str, Any]:
        found = await anyio.to_thread.run_sync(read, "/" + path[:199])
        return {"status": "ok", "found": found}

    @app.api_route("/{path:path}", methods=["POST", "PUT", "PATCH", "DELETE"])
    async def change(path: str, request: Request) -> dict[str, Any]:
        body = await request.body()
        if body:
            try:
                await request.json()  # parsed, as the study server parses every body
            except ValueError:
                raise HTTPException(status_code=422, detail="the body is not JSON") from None
        new = await anyio.to_thread.run_sync(write, "/" + path[:199], len(body))
        return {"status": "ok", "id": new}

    return app


def create_floor_app_from_environment() -> FastAPI:
    """The floor app of a worker process (`--workers` > 1): its database from the environment."""
    return create_floor_app(make_engine(os.environ[_URL_VARIABLE]))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m analysis.floor_app", description=__doc__)
    parser.add_argument("--port", type=int, required=True, help="port on 127.0.0.1")
    parser.add_argument("--database-url", required=True, help="SQLite file or PostgreSQL")
    parser.add_argument("--workers", type=int, default=1, help="server processes (default 1)")
    args = parser.parse_args(argv)
    if args.workers < 1:
        parser.error("--workers must be at least 1")
    common: dict[str, Any] = {
        "host": "127.0.0.1",
        "port": args.port,
        "proxy_headers": False,
        "timeout_graceful_shutdown": 10,
    }
    engine = make_engine(args.database_url)
    if args.workers == 1:
        uvicorn.run(create_floor_app(engine), **common)
        return 0
    metadata.create_all(engine)  # once, before the workers race to
    engine.dispose()
    os.environ[_URL_VARIABLE] = args.database_url
    uvicorn.run(
        "analysis.floor_app:create_floor_app_from_environment",
        factory=True,
        workers=args.workers,
        **common,
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
