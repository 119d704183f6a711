"""`oni report`: replay what a run dir holds that the backend has not acknowledged.

For a trainer that ended while the backend was down (or a standalone run to be stored after the
fact): the same reporter as in ``oni train --report-url``, run once to the end of the files.
"""

import argparse
import sys
from pathlib import Path
from typing import Any


def _report(args: argparse.Namespace) -> int:
    from oni_core.run_layout import REJECTED_FILE
    from trainer.reporter.client import BackendLink, read_token
    from trainer.reporter.reporter import Reporter, say

    try:
        read_token(args.token_file)
    except (OSError, ValueError) as error:
        print(f"oni report: error: --token-file: {error}", file=sys.stderr)
        return 2
    if not args.out.is_dir():
        print(f"oni report: error: --out: no such run directory: {args.out}", file=sys.stderr)
        return 2
    link = BackendLink(args.url, args.run_id, str(args.token_file.resolve()))
    reporter = Reporter(args.out, link)
    try:
        acknowledged = reporter.replay(args.timeout_s)
    finally:
        reporter.client.close()
    if acknowledged and not reporter.batches_rejected:
        say(f"{args.out}: everything acknowledged ({reporter.batches_sent} batches sent now)")
        return 0
    if reporter.batches_rejected:
        say(f"{reporter.batches_rejected} batches rejected; see {args.out / REJECTED_FILE}")
    return 1


def add_report_parser(commands: Any) -> None:
    parser = commands.add_parser(
        "report", help="send a run dir's records the backend has not acknowledged (replay)"
    )
    parser.add_argument("--out", type=Path, required=True, help="the run directory")
    parser.add_argument("--url", required=True, help="backend base URL, e.g. http://127.0.0.1:8000")
    parser.add_argument("--run-id", type=int, required=True)
    parser.add_argument(
        "--token-file", type=Path, required=True, help="file holding the run's token"
    )
    parser.add_argument(
        "--timeout-s", type=float, default=300.0,
        help="give up (exit 1) if the backend has not taken everything by then",
    )  # fmt: skip
    parser.set_defaults(func=_report)


def _import(args: argparse.Namespace) -> int:
    from trainer.reporter.importer import import_dir

    return import_dir(args)


def add_import_parser(commands: Any) -> None:
    parser = commands.add_parser(
        "import", help="make a standalone `oni train` run directory a run of the backend"
    )
    parser.add_argument("dir", type=Path, help="the run directory (oni train --out)")
    parser.add_argument("--url", required=True, help="backend base URL, e.g. http://127.0.0.1:8000")
    parser.add_argument(
        "--token-file", type=Path, required=True,
        help="file holding an admin token (automation, with --records-only)",
    )  # fmt: skip
    parser.add_argument("--name", default=None, help="the run's name (default: task-method)")
    parser.add_argument(
        "--records-only", action="store_true",
        help="the backend cannot see DIR (another host): store the records, not the files",
    )  # fmt: skip
    parser.add_argument("--timeout-s", type=float, default=600.0,
                        help="give up on the records (exit 1) after this long")  # fmt: skip
    parser.set_defaults(func=_import)
