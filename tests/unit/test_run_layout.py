"""The run directory's file names live in oni_core/run_layout.py only: a name written
as a literal anywhere else in the code fails here, and so does a renamed file, which would
orphan the files of every run already on disk."""

import ast
import re
from pathlib import Path

import oni_core.run_layout as layout

ROOT = Path(__file__).resolve().parents[2]
SOURCES = ("backend", "trainer", "oni_core", "oni_client", "bench")
LAYOUT = Path(layout.__file__).resolve()


def _names() -> tuple[set[str], set[str]]:
    """(names no path-like string may hold, as the whole string or a segment; names no path may
    be built with): a name with a dot or a dash is distinctive anywhere, a bare word ("run",
    "train") only as a piece of a path (``/``, ``Path(...)``, a glob)."""
    names = {
        value for key, value in vars(layout).items() if key.isupper() and isinstance(value, str)
    }
    names |= {layout.import_state_file(0).split("0")[0], layout.checkpoint_glob(0).split("0")[0]}
    distinctive = {name for name in names if "." in name or "-" in name or name.endswith("_p")}
    return distinctive, names - distinctive


def _docstrings(tree: ast.AST) -> set[int]:
    ids = set()
    for node in ast.walk(tree):
        body = getattr(node, "body", None)
        first = body[0] if isinstance(body, list) and body else None
        if isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant):
            ids.add(id(first.value))
    return ids


def _in_a_path(node: ast.Constant, parents: dict[int, ast.AST]) -> bool:
    parent = parents.get(id(node))
    if isinstance(parent, ast.BinOp) and isinstance(parent.op, ast.Div):
        return True
    if isinstance(parent, ast.Assign):  # FOO_DIR = "traces": a layout constant of its own
        return any(
            isinstance(target, ast.Name)
            and target.id.endswith(("_DIR", "_FILE", "_OUT", "EXPERIMENT"))
            for target in parent.targets
        )
    if isinstance(parent, ast.Call):
        func = parent.func
        name = func.attr if isinstance(func, ast.Attribute) else getattr(func, "id", "")
        return name in ("Path", "joinpath", "PurePath", "glob", "rglob")
    return False


def literals(source: str) -> list[tuple[int, str]]:
    """(line, string) of every run-directory file name ``source`` writes as a literal."""
    distinctive, bare = _names()
    tree = ast.parse(source)
    docstrings = _docstrings(tree)
    parents = {id(child): node for node in ast.walk(tree) for child in ast.iter_child_nodes(node)}
    found: list[tuple[int, int, str]] = []
    for node in ast.walk(tree):
        if not isinstance(node, ast.Constant) or not isinstance(node.value, str):
            continue
        if id(node) in docstrings:
            continue
        text = node.value
        if not text or any(c.isspace() for c in text):
            continue  # prose (help texts, messages), or no name at all
        if any(re.match(rf"(.*/)?{re.escape(name)}", text) for name in distinctive) or (
            text in bare and _in_a_path(node, parents)
        ):
            found.append((node.lineno, node.col_offset, text))
    return [(line, text) for line, _, text in sorted(found)]


def test_run_directory_file_names_are_written_only_in_the_layout_module() -> None:
    offenders = []
    for top in SOURCES:
        for path in sorted((ROOT / top).rglob("*.py")):
            if path.resolve() == LAYOUT:
                continue
            for line, text in literals(path.read_text()):
                offenders.append(f"{path.relative_to(ROOT)}:{line}: {text!r}")
    assert offenders == [], "use oni_core.run_layout instead:\n" + "\n".join(offenders)


def test_the_check_sees_a_literal_in_code_but_not_in_prose() -> None:
    source = '''
"""Writes metrics.jsonl and run/config.json."""
from pathlib import Path

def f(out: Path, kind: str) -> Path:
    """Appends to labels.jsonl."""
    if kind == "run":  # a token role, no path
        return out / "run" / "config.json"
    return Path(out, "traces") / f"reporter-import-{kind}.json"
'''
    assert literals(source) == [
        (8, "run"), (8, "config.json"), (9, "traces"), (9, "reporter-import-"),
    ]  # fmt: skip


def test_the_names_on_disk_are_the_ones_runs_already_have() -> None:
    backend = (
        layout.TRAINER_OUT, layout.TOKEN_FILE, layout.LLM_KEY_FILE, layout.PROMPT_FILE,
        layout.LOG_FILE, layout.EXIT_CODE_FILE, layout.PID_FILE, layout.SLURM_SCRIPT_FILE,
    )  # fmt: skip
    assert backend == (
        "train", "run-token", "llm-api-key", "prompt.json", "train.log", "exit_code", "job.pid",
        "slurm.sbatch",
    )  # fmt: skip
    assert (layout.EXPERIMENT, layout.CONFIG_FILE, layout.TRACES_DIR, layout.TTYREC_DIR) == (
        "run", "config.json", "traces", "ttyrec",
    )  # fmt: skip
    assert layout.SPOOL_FILES == ("events.jsonl", "labels.jsonl", "captions.jsonl", "metrics.jsonl")
    assert (layout.REPORTER_STATE_FILE, layout.REJECTED_FILE) == (
        "reporter.json", "reporter-rejected.jsonl",
    )  # fmt: skip
    assert layout.import_state_file(7) == "reporter-import-7.json"
    assert layout.checkpoint_glob(0) == "checkpoint_p0/checkpoint_*_*.pth"
    assert layout.checkpoint_glob() == "checkpoint_p*/checkpoint_*_*.pth"
