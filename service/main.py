"""Console entry point ``rfvol-service``: settings from the environment, then uvicorn."""

from __future__ import annotations

import argparse
import logging
from collections.abc import Sequence

import uvicorn

from service.app import create_app
from service.config import Settings
from service.store import without_password

__all__ = ["main"]


def main(argv: Sequence[str] | None = None) -> int:
    """Run the service; ``--host`` and ``--port`` override ``RFVOL_HOST`` / ``RFVOL_PORT``."""
    parser = argparse.ArgumentParser(prog="rfvol-service", description="Serve the rfvol planner over HTTP.")
    parser.add_argument("--host", help="listen address (RFVOL_HOST)")
    parser.add_argument("--port", type=int, help="listen port (RFVOL_PORT)")
    args = parser.parse_args(argv)
    overrides = {k: v for k, v in {"host": args.host, "port": args.port}.items() if v is not None}
    settings = Settings(**overrides)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    logging.getLogger("rfvol.service").info(
        "rfvol service on http://%s:%d (database %s, meshes %s)",
        settings.host,
        settings.port,
        without_password(settings.database),
        settings.meshes_dir,
    )
    # One process per uvicorn: scenes' fields live in its memory; with SQLite it is the single writer.
    uvicorn.run(create_app(settings), host=settings.host, port=settings.port, workers=1, log_level="info")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
