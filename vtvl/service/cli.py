"""`vtvl serve`: the REST service under uvicorn (imports FastAPI only when run)."""
from __future__ import annotations

import argparse
import logging


def cmd_serve(args) -> int:
    import uvicorn
    from vtvl.service.config import load_config
    from vtvl.service.main import create_app
    cfg = load_config(args.config, db=args.db, host=args.host, port=args.port, lcm_url=args.lcm)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    app = create_app(cfg)
    uvicorn.run(app, host=cfg.host, port=cfg.port, log_level=args.log_level, timeout_graceful_shutdown=3,
                access_log=args.access_log)
    return 0


def register(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser("serve", help="run the REST service (uvicorn) over a study store")
    p.add_argument("--config", default=None, help="TOML configuration (deploy/config.example.toml)")
    p.add_argument("--db", default=None, help="SQLite store (overrides the configuration's)")
    p.add_argument("--host", default=None, help="bind address (default 127.0.0.1)")
    p.add_argument("--port", type=int, default=None, help="port (default 8720)")
    p.add_argument("--lcm", default=None, metavar="URL", help="subscribe to worker progress on this LCM URL")
    p.add_argument("--log-level", default="info")
    p.add_argument("--access-log", action="store_true", help="log every request")
    p.set_defaults(func=cmd_serve)
    return p
