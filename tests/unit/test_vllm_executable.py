"""Which vllm `oni llm serve --engine vllm` runs: --vllm-bin, $ONI_VLLM_BIN, the checkout's
.venv-vllm (`make vllm`), the one beside the interpreter, PATH's; and which one a Slurm run's LLM
component runs (the backend's ONI_VLLM_BIN). Fake executables in tmp_path stand in for vLLM, which
lives in a venv of its own and is never imported."""

import argparse
import sys
from pathlib import Path

import pytest

from backend.db.models import Run
from backend.services.jobs import _llm_server
from backend.settings import Settings
from trainer import llm_server
from trainer.llm_server import VLLM_BIN_ENV, LLMServerError, vllm_executable

PLACES = ("explicit", "env", "checkout", "beside", "path")


def _executable(path: Path) -> str:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("#!/bin/sh\n")
    path.chmod(0o755)
    return str(path)


@pytest.fixture
def places(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> dict[str, str]:
    """A vllm in each place, with this machine's real ones out of the way."""
    found = {place: _executable(tmp_path / place / "bin" / "vllm") for place in PLACES}
    monkeypatch.setenv(VLLM_BIN_ENV, found["env"])
    monkeypatch.setattr(llm_server, "VLLM_VENV", tmp_path / "checkout")
    monkeypatch.setattr(sys, "executable", str(tmp_path / "beside" / "bin" / "python"))
    monkeypatch.setenv("PATH", str(tmp_path / "path" / "bin"))
    return found


def test_each_place_is_taken_only_when_those_before_it_are_empty(
    places: dict[str, str], monkeypatch: pytest.MonkeyPatch
) -> None:
    assert vllm_executable(places["explicit"]) == places["explicit"]
    assert vllm_executable() == places["env"]
    monkeypatch.delenv(VLLM_BIN_ENV)
    for place in PLACES[2:]:
        assert vllm_executable() == places[place]
        Path(places[place]).unlink()
    with pytest.raises(LLMServerError, match="make vllm") as caught:
        vllm_executable()
    assert caught.value.option == "--engine vllm" and VLLM_BIN_ENV in str(caught.value)


def test_a_named_vllm_that_is_missing_is_an_error_not_a_fallback(
    places: dict[str, str], monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    absent = str(tmp_path / "absent" / "vllm")
    with pytest.raises(LLMServerError, match="absent/vllm") as caught:
        vllm_executable(absent)
    assert caught.value.option == "--vllm-bin"
    monkeypatch.setenv(VLLM_BIN_ENV, absent)
    with pytest.raises(LLMServerError, match=VLLM_BIN_ENV):
        vllm_executable()


def test_a_file_that_is_not_executable_is_passed_over(
    places: dict[str, str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.delenv(VLLM_BIN_ENV)
    Path(places["checkout"]).chmod(0o644)
    assert vllm_executable() == places["beside"]


def test_oni_llm_serve_runs_the_vllm_found(
    places: dict[str, str], monkeypatch: pytest.MonkeyPatch
) -> None:
    parser = argparse.ArgumentParser()
    llm_server.add_llm_parser(parser.add_subparsers())
    serve = ["llm", "serve", "--engine", "vllm", "--model", "/models/m", "--port", "8081"]
    command = llm_server.resolve_command(parser.parse_args(serve))
    assert command == [places["env"], "serve", "/models/m", "--host", "127.0.0.1", "--port", "8081"]
    command = llm_server.resolve_command(parser.parse_args([*serve, "--vllm-bin", places["path"]]))
    assert command[0] == places["path"]


def test_a_slurm_runs_llm_component_runs_the_backends_vllm_bin(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.delenv(VLLM_BIN_ENV, raising=False)  # the setting reads the same variable
    run = Run(scheduler="slurm", llm_url=None, llm_model="Llama-3.1-8B-Instruct")
    on_path = _llm_server(run, Settings(slurm_llm_model_path="/m"))
    assert on_path is not None and on_path.command[:2] == ["vllm", "serve"]
    shared = "/shared/oni-lab/.venv-vllm/bin/vllm"
    spec = _llm_server(run, Settings(slurm_llm_model_path="/m", vllm_bin=shared))
    assert spec is not None and spec.command[:3] == [shared, "serve", "/m"]
