"""The ``oni`` command line: serve the backend, migrate the database, manage tokens, print the
API schema."""

from __future__ import annotations

import argparse
import logging.config
import os
import signal
import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypedDict

from backend.logs import log_config
from backend.settings import Settings, get_settings

if TYPE_CHECKING:
    from sqlalchemy.orm import Session

    from trainer.llm_server import ServerProcess


class _ServeOptions(TypedDict):
    host: str
    port: int
    log_config: dict[str, Any]


def _serve(args: argparse.Namespace) -> int:
    import uvicorn

    from backend.app import create_app

    settings = get_settings()
    host = args.host or settings.host
    port = args.port or settings.port
    llm = None
    if settings.llm_url is None and not args.no_llm:
        llm = _start_embedded_llm(settings)
        if llm is not None:
            # Through the environment, so whatever the backend spawns sees the same URL.
            os.environ["ONI_LLM_URL"] = llm.url
            get_settings.cache_clear()
            settings = get_settings()
    if not args.no_demo:
        os.environ.setdefault("ONI_DEMO_RUN", "true")
    # Trainers report to this backend: the URL they reach it at follows the chosen port.
    os.environ.setdefault("ONI_PUBLIC_URL", f"http://{host}:{port}")
    get_settings.cache_clear()
    settings = get_settings()
    print(f"ONI Lab dashboard: http://{host}:{port}/", flush=True)
    logs = log_config(settings.log_level, settings.log_format)
    logging.config.dictConfig(logs)  # ONI's loggers from here on; uvicorn applies it again
    serve: _ServeOptions = {"host": host, "port": port, "log_config": logs}
    if llm is None:
        uvicorn.run(create_app(settings), **serve)
        return 0
    # uvicorn re-raises a SIGTERM after its graceful shutdown, which would kill us before the
    # `finally` below could stop the LLM server; turned into SystemExit, it unwinds normally.
    previous = signal.signal(signal.SIGTERM, _exit_on_signal)
    try:
        uvicorn.run(create_app(settings), **serve)
    finally:
        llm.stopping.set()
        llm.server.stop()
        signal.signal(signal.SIGTERM, previous)
    return 0


def _exit_on_signal(signum: int, _frame: object) -> None:
    raise SystemExit(128 + signum)


class _ManagedLLM:
    def __init__(self, server: ServerProcess) -> None:
        self.server = server
        self.url = server.url
        self.stopping = threading.Event()

    def announce_when_ready(self, timeout_s: float = 120) -> None:
        try:
            self.server.wait_until_ready(timeout_s)
        except (RuntimeError, TimeoutError) as err:
            if not self.stopping.is_set():
                print(
                    f"ONI Lab LLM server failed: {err}; last lines of {self.server.log_path}:\n"
                    f"{self.server.log_tail()}",
                    file=sys.stderr,
                    flush=True,
                )
            return
        print(f"ONI Lab LLM server: {self.url} ({self.server.model}, llama.cpp)", flush=True)


def _start_embedded_llm(settings: Settings) -> _ManagedLLM | None:
    from trainer.llm_server import LLMServerError, start_embedded_server

    log_path = settings.data_dir / "llm-server.log"
    try:
        server = start_embedded_server(
            log_path, port=settings.llm_port, model_name=settings.llm_model
        )
    except LLMServerError as err:
        # The dashboard is still useful without it; say how to get one instead of failing.
        print(
            f"ONI Lab LLM server: not started ({err}); set ONI_LLM_URL to use another server, "
            "or pass --no-llm",
            file=sys.stderr,
            flush=True,
        )
        return None
    print(f"ONI Lab LLM server: starting on port {settings.llm_port} (log {log_path})", flush=True)
    managed = _ManagedLLM(server)
    # Off the main thread: the backend does not wait for the model to load.
    threading.Thread(target=managed.announce_when_ready, name="llm-ready", daemon=True).start()
    return managed


def _db_upgrade(args: argparse.Namespace) -> int:
    from backend.db import migrate

    url = get_settings().resolved_database_url
    migrate.upgrade(url, args.revision)
    print(f"database at revision {migrate.current_revision(url)}")
    return 0


def _db_downgrade(args: argparse.Namespace) -> int:
    from backend.db import migrate

    url = get_settings().resolved_database_url
    migrate.downgrade(url, args.revision)
    print(f"database at revision {migrate.current_revision(url)}")
    return 0


@contextmanager
def _database() -> Iterator[Session]:
    """A session on the configured database, migrated to the newest schema first."""
    from backend.db import migrate
    from backend.db.session import make_engine, make_session_factory

    url = get_settings().resolved_database_url
    migrate.upgrade(url)
    engine = make_engine(url)
    try:
        with make_session_factory(engine)() as session:
            yield session
    finally:
        engine.dispose()


def _token_create(args: argparse.Namespace) -> int:
    from backend.services.tokens import create_token

    with _database() as session:
        token, secret = create_token(session, args.name, args.role)
        session.commit()
        print(
            f"created {args.role} token {token.id} ({args.name}); it is shown only once:",
            file=sys.stderr,
        )
    print(secret)
    return 0


def _token_list(args: argparse.Namespace) -> int:
    from backend.services.tokens import list_tokens

    with _database() as session:
        tokens = list_tokens(session, include_run_tokens=args.runs)
        print(f"{'id':>5}  {'role':<10}  {'created (UTC)':<19}  {'revoked (UTC)':<19}  name")
        for t in tokens:
            revoked = f"{t.revoked_at:%Y-%m-%d %H:%M:%S}" if t.revoked_at else "-"
            print(f"{t.id:>5}  {t.role:<10}  {t.created_at:%Y-%m-%d %H:%M:%S}  {revoked:<19}  "
                  f"{t.name}")  # fmt: skip
    return 0


def _token_revoke(args: argparse.Namespace) -> int:
    from backend.db.models import Token
    from backend.services.tokens import revoke_token

    with _database() as session:
        token = session.get(Token, args.id)
        if token is None:
            print(f"oni token revoke: error: token {args.id} does not exist", file=sys.stderr)
            return 2
        revoke_token(session, token)
        session.commit()
        print(f"revoked {token.role} token {token.id} ({token.name}) at {token.revoked_at:%c}")
    return 0


def _openapi(args: argparse.Namespace) -> int:
    import json

    from backend.app import create_app

    schema = json.dumps(create_app().openapi(), indent=2, sort_keys=True) + "\n"
    if args.out is None:
        sys.stdout.write(schema)
    else:
        args.out.write_text(schema)
    return 0


def build_parser() -> argparse.ArgumentParser:
    from backend import __version__

    parser = argparse.ArgumentParser(prog="oni", description=__doc__)
    parser.add_argument("--version", action="version", version=f"oni {__version__}")
    commands = parser.add_subparsers(dest="command", required=True)

    serve = commands.add_parser("serve", help="run the backend and dashboard")
    serve.add_argument("--host", help="bind address (default $ONI_HOST or 127.0.0.1)")
    serve.add_argument("--port", type=int, help="port (default $ONI_PORT or 8000)")
    serve.add_argument(
        "--no-llm",
        action="store_true",
        help="do not start the embedded LLM server (it starts unless $ONI_LLM_URL is set)",
    )
    serve.add_argument(
        "--no-demo", action="store_true", help="do not queue the demo run on an empty database"
    )
    serve.set_defaults(func=_serve)

    db = commands.add_parser("db", help="database migrations").add_subparsers(
        dest="db_command", required=True
    )
    upgrade = db.add_parser("upgrade", help="apply migrations (default: to the newest)")
    upgrade.add_argument("revision", nargs="?", default="head")
    upgrade.set_defaults(func=_db_upgrade)
    downgrade = db.add_parser("downgrade", help="revert migrations to REVISION ('base': all)")
    downgrade.add_argument("revision")
    downgrade.set_defaults(func=_db_downgrade)

    token = commands.add_parser("token", help="API tokens").add_subparsers(
        dest="token_command", required=True
    )
    create = token.add_parser("create", help="create a token and print its secret once")
    create.add_argument("--role", required=True, choices=["admin", "automation"])
    create.add_argument("--name", default="cli")
    create.set_defaults(func=_token_create)
    listing = token.add_parser("list", help="list tokens (never their secrets)")
    listing.add_argument("--runs", action="store_true", help="include the runs' own tokens")
    listing.set_defaults(func=_token_list)
    revoke = token.add_parser("revoke", help="revoke a token: refused from its next request on")
    revoke.add_argument("id", type=int)
    revoke.set_defaults(func=_token_revoke)

    openapi = commands.add_parser(
        "openapi", help="print the REST API's OpenAPI schema (the dashboard's types come from it)"
    )
    openapi.add_argument("--out", type=Path, help="write it to this file instead")
    openapi.set_defaults(func=_openapi)

    from trainer.cli import add_eval_parser, add_train_parser
    from trainer.llm_server import add_llm_parser
    from trainer.motif_cli import add_motif_parser
    from trainer.reporter.cli import add_import_parser, add_report_parser

    add_train_parser(commands)
    add_eval_parser(commands)
    add_report_parser(commands)
    add_import_parser(commands)
    add_motif_parser(commands)
    add_llm_parser(commands)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    # `oni train` passes the flags it does not know to Sample Factory's parser (trainer/sf_args.py).
    args, unknown = parser.parse_known_args(argv)
    if unknown and args.command != "train":
        parser.error(f"unrecognized arguments: {' '.join(unknown)}")
    args.sf_args = unknown
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
