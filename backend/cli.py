"""The ``oni`` command line: serve the backend, migrate the database, manage tokens."""

import argparse
import sys

from backend.settings import get_settings


def _serve(args: argparse.Namespace) -> int:
    import uvicorn

    from backend.app import create_app

    settings = get_settings()
    host = args.host or settings.host
    port = args.port or settings.port
    print(f"ONI Lab dashboard: http://{host}:{port}/", flush=True)
    uvicorn.run(create_app(settings), host=host, port=port, log_level=settings.log_level)
    return 0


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


def _token_create(args: argparse.Namespace) -> int:
    from backend.db import migrate
    from backend.db.session import make_engine, make_session_factory
    from backend.services.tokens import create_token

    url = get_settings().resolved_database_url
    migrate.upgrade(url)
    engine = make_engine(url)
    with make_session_factory(engine)() as session:
        token, secret = create_token(session, args.name, args.role)
        session.commit()
        print(
            f"created {args.role} token {token.id} ({args.name}); it is shown only once:",
            file=sys.stderr,
        )
    engine.dispose()
    print(secret)
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="oni", description=__doc__)
    commands = parser.add_subparsers(dest="command", required=True)

    serve = commands.add_parser("serve", help="run the backend and dashboard")
    serve.add_argument("--host", help="bind address (default $ONI_HOST or 127.0.0.1)")
    serve.add_argument("--port", type=int, help="port (default $ONI_PORT or 8000)")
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

    from trainer.cli import add_train_parser

    add_train_parser(commands)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
