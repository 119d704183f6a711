"""docker-compose.yml, docker/Dockerfile and .env.example agree with the code that reads them.

There is no Docker engine on these machines, so nothing here builds or starts a container. The
files are parsed instead (compose as YAML, the Dockerfile by a small line parser) and checked
against what the backend and trainer actually read: every ONI_* name is a field of
``backend.settings.Settings`` or a documented compose-only variable, every value passes the
settings' own validation, ports and URLs point at the services that serve them, every command
parses with ``backend.cli.build_parser()``, images are pinned, volumes exist.
``deployment_problems`` returns what is wrong; the last tests break copies of the files on
purpose and see it notice.
"""

import json
import re
import shlex
import tomllib
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any
from urllib.parse import urlsplit

import pytest
import yaml
from packaging.specifiers import SpecifierSet
from pydantic import ValidationError, create_model
from pydantic_settings import BaseSettings

from backend.app import create_app
from backend.cli import build_parser
from backend.settings import Settings

ROOT = Path(__file__).resolve().parents[2]
COMPOSE, DOCKERFILE, ENV_EXAMPLE = "docker-compose.yml", "docker/Dockerfile", ".env.example"
VLLM_REQUIREMENTS = "requirements/vllm.txt"
# Read by the checks but owned elsewhere: the pins and versions the deployment must follow.
FILES = (
    COMPOSE, DOCKERFILE, ENV_EXAMPLE, "pyproject.toml", "Makefile", "frontend/package.json",
    VLLM_REQUIREMENTS,
)  # fmt: skip
# The guides whose install steps a user copies: they must install what resolves.
INSTALL_DOCS = ("docs/gpu.md", "docs/slurm.md", "docs/llm-server.md")

# ONI_* variables that are not backend settings: only docker-compose.yml reads them, to configure
# the vllm and trainer services and the host side of the backend (documented in .env.example).
COMPOSE_ONLY = {
    "ONI_VLLM_MODEL_DIR": "host folder of the weights, mounted read-only at /models",
    "ONI_VLLM_MODEL": "the model's path inside the vllm container",
    "ONI_VLLM_GPU_COUNT": "GPUs reserved for vLLM, and its tensor-parallel size",
    "ONI_VLLM_GPU_MEMORY_UTILIZATION": "vllm serve --gpu-memory-utilization",
    "ONI_VLLM_MAX_MODEL_LEN": "vllm serve --max-model-len",
    "ONI_BACKEND_PORT": "host port published for the backend",
    "ONI_TRAINER_NAME": "run folder of the standalone trainer under /data/standalone",
    "ONI_TRAINER_TASK": "oni train --task of the standalone trainer",
    "ONI_TRAINER_METHOD": "oni train --method of the standalone trainer",
    "ONI_TRAINER_STEPS": "oni train --steps of the standalone trainer",
}
ONI_NAME = re.compile(r"\bONI_[A-Z0-9_]+\b")
# ${NAME}, ${NAME:-default}, ${NAME-default}, ${NAME:?error}; `$$` is a literal dollar.
INTERPOLATION = re.compile(r"(?<!\$)\$\{([A-Za-z_][A-Za-z0-9_]*)(?:(:?[-?])([^}]*))?\}")


# --- Parsing --------------------------------------------------------------------------------


@dataclass
class Stage:
    """One FROM of a Dockerfile: what the checks read of it. ENV is inherited from its base
    stage (``FROM trainer AS backend``), as Docker does."""

    name: str
    base: str
    env: dict[str, str] = field(default_factory=dict)
    expose: list[int] = field(default_factory=list)
    cmd: list[str] | None = None
    healthcheck: list[str] | None = None
    copy_sources: list[str] = field(default_factory=list)
    runs: list[str] = field(default_factory=list)


def dockerfile_instructions(text: str) -> Iterator[tuple[str, str]]:
    """(INSTRUCTION, arguments), continuation lines joined and comment lines dropped."""
    logical = ""
    for line in text.splitlines():
        stripped = line.strip()
        if stripped.startswith("#") or (not stripped and not logical):
            continue
        if stripped.endswith("\\"):
            logical += stripped[:-1] + " "
            continue
        logical += stripped
        instruction, _, args = logical.partition(" ")
        yield instruction.upper(), args.strip()
        logical = ""
    if logical:
        raise ValueError(f"Dockerfile ends inside a continued line: {logical!r}")


def _exec_form(args: str, what: str) -> list[str]:
    try:
        argv = json.loads(args)
    except json.JSONDecodeError:
        argv = None
    if not isinstance(argv, list) or not all(isinstance(a, str) for a in argv):
        # Shell form would put sh in between, and SIGTERM would never reach `oni`.
        raise ValueError(f"{what} must be in exec form (a JSON list of strings): {args!r}")
    return argv


def parse_dockerfile(text: str) -> dict[str, Stage]:
    stages: dict[str, Stage] = {}
    stage: Stage | None = None
    for instruction, args in dockerfile_instructions(text):
        if instruction == "FROM":
            words = args.split()
            base = words[0]
            name = words[2] if len(words) == 3 and words[1].upper() == "AS" else base
            inherited = stages.get(base)
            stage = Stage(name=name, base=base, env=dict(inherited.env) if inherited else {})
            stages[name] = stage
            continue
        if stage is None:
            if instruction != "ARG":
                raise ValueError(f"{instruction} before the first FROM")
            continue
        if instruction == "ENV":
            for word in shlex.split(args):
                name, sep, value = word.partition("=")
                if not sep:
                    raise ValueError(f"ENV takes NAME=VALUE pairs: {args!r}")
                stage.env[name] = value
        elif instruction == "EXPOSE":
            stage.expose += [int(port.split("/")[0]) for port in args.split()]
        elif instruction == "CMD":
            stage.cmd = _exec_form(args, "CMD")
        elif instruction == "ENTRYPOINT":
            raise ValueError("the image has no ENTRYPOINT: compose commands start with `oni`")
        elif instruction == "HEALTHCHECK":
            _options, _, command = args.partition("CMD ")
            stage.healthcheck = _exec_form(command, "HEALTHCHECK CMD")
        elif instruction == "COPY":
            words = shlex.split(args)
            if not any(w.startswith("--from=") for w in words):  # from another stage: no repo path
                stage.copy_sources += [w for w in words if not w.startswith("--")][:-1]
        elif instruction == "RUN":
            stage.runs.append(args)
    return stages


def parse_env_file(text: str) -> dict[str, str]:
    values = {}
    for number, line in enumerate(text.splitlines(), 1):
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        name, sep, value = line.partition("=")
        if not sep or not re.fullmatch(r"[A-Z_][A-Z0-9_]*", name) or " #" in value:
            raise ValueError(f"{ENV_EXAMPLE} line {number}: expected NAME=value, got {line!r}")
        values[name] = value
    return values


def _strings(node: Any) -> Iterator[str]:
    """Every string in a YAML tree, mapping keys included."""
    if isinstance(node, str):
        yield node
    elif isinstance(node, Mapping):
        for key, value in node.items():
            yield from _strings(key)
            yield from _strings(value)
    elif isinstance(node, list):
        for item in node:
            yield from _strings(item)


def interpolate(node: Any, env: Mapping[str, str]) -> Any:
    """The compose tree with ${...} replaced from the .env file, as `docker compose` does."""

    def substitute(match: re.Match[str]) -> str:
        name, operator, argument = match.groups()
        value = env.get(name)
        if operator in (":-", "-") and (value is None or (operator == ":-" and value == "")):
            return argument
        return value or ""

    if isinstance(node, str):
        return INTERPOLATION.sub(substitute, node).replace("$$", "$")
    if isinstance(node, Mapping):
        return {key: interpolate(value, env) for key, value in node.items()}
    if isinstance(node, list):
        return [interpolate(item, env) for item in node]
    return node


def as_env(environment: Any) -> dict[str, str]:
    """A service's `environment`, given as a mapping or as a list of NAME=value."""
    if isinstance(environment, Mapping):
        return {k: "" if v is None else str(v) for k, v in environment.items()}
    return dict(item.partition("=")[::2] for item in environment or [])


def vllm_pin(requirements: str) -> str:
    """The version of vllm==VERSION in requirements/vllm.txt."""
    found = re.search(r"^vllm==([\w.]+)\s*$", requirements, re.MULTILINE)
    if found is None:
        raise ValueError(f"{VLLM_REQUIREMENTS} pins no vllm==VERSION")
    return found.group(1)


def option(argv: list[str], flag: str) -> str | None:
    return argv[argv.index(flag) + 1] if flag in argv[:-1] else None


def healthcheck_url(argv: list[str]) -> str | None:
    found = re.search(r"https?://[^\s'\"]+", " ".join(argv))
    return found.group(0) if found else None


# --- Checks ---------------------------------------------------------------------------------


@dataclass
class Deployment:
    texts: Mapping[str, str]
    settings_cls: type[BaseSettings]
    problems: list[str] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.env_file = parse_env_file(self.texts[ENV_EXAMPLE])
        self.raw = yaml.safe_load(self.texts[COMPOSE])
        self.compose = interpolate(self.raw, self.env_file)
        self.services: dict[str, dict[str, Any]] = self.compose["services"]
        self.stages = parse_dockerfile(self.texts[DOCKERFILE])
        self.pyproject = tomllib.loads(self.texts["pyproject.toml"])

    def fail(self, message: str) -> None:
        self.problems.append(message)

    def service_env(self, name: str) -> dict[str, str]:
        return as_env(self.services.get(name, {}).get("environment"))

    def stage_of(self, service: str) -> Stage | None:
        target = self.services[service].get("build", {}).get("target")
        return self.stages.get(target) if target else None

    def setting(self, name: str) -> Any:
        """A setting of the backend container (None when the settings have no such field)."""
        return getattr(self.backend_settings, name, None)

    @cached_property
    def backend_settings(self) -> BaseSettings | None:
        """The backend container's settings: the image's ENV, then compose's environment."""
        stage = self.stage_of("backend")
        env = {**(stage.env if stage else {}), **self.service_env("backend")}
        prefix = "ONI_"
        values = {k[len(prefix) :].lower(): v for k, v in env.items() if k.startswith(prefix)}
        known = {k: v for k, v in values.items() if k in self.settings_cls.model_fields}
        try:  # model_validate, not the constructor: the test's own environment must not count
            return self.settings_cls.model_validate(known)
        except ValidationError as err:
            self.fail(f"backend environment is refused by Settings: {err}")
            return None


def check_variable_names(d: Deployment) -> None:
    settings = {f"ONI_{name.upper()}" for name in d.settings_cls.model_fields}
    sources = {COMPOSE: d.texts[COMPOSE], DOCKERFILE: d.texts[DOCKERFILE]}
    sources[ENV_EXAMPLE] = "\n".join(d.env_file)  # names only: comments may mention anything
    for source, text in sources.items():
        for name in sorted(set(ONI_NAME.findall(text))):
            if name not in settings and name not in COMPOSE_ONLY:
                d.fail(f"{source}: {name} is neither a backend setting nor a compose-only variable")
    used = {m.group(1) for s in _strings(d.raw) for m in INTERPOLATION.finditer(s)}
    for name in sorted(used - set(d.env_file)):
        d.fail(f"{COMPOSE} reads ${{{name}}}, which {ENV_EXAMPLE} does not document")
    for name in sorted(set(d.env_file) - used):
        d.fail(f"{ENV_EXAMPLE} documents {name}, which {COMPOSE} never reads")
    for name in sorted(set(COMPOSE_ONLY) - used):
        d.fail(f"compose-only variable {name} is not used by {COMPOSE}")


def check_backend(d: Deployment) -> None:
    backend, stage = d.services.get("backend"), d.stage_of("backend")
    if backend is None or stage is None:
        d.fail("the backend service must build a target of docker/Dockerfile")
        return
    port = d.setting("port")
    if port not in stage.expose:
        d.fail(f"the backend listens on {port} (ONI_PORT) but the image exposes {stage.expose}")
    published = [str(p).rpartition(":")[2] for p in backend.get("ports", [])]
    if published != [str(port)]:
        d.fail(f"the backend listens on {port} (ONI_PORT) but compose publishes {published}")
    routes = set(create_app(Settings()).openapi()["paths"])
    for where, check in (("compose", backend.get("healthcheck", {}).get("test")),
                         ("Dockerfile", stage.healthcheck)):  # fmt: skip
        url = urlsplit(healthcheck_url(check or []) or "")
        if url.port != port or url.path not in routes:
            d.fail(f"the backend's {where} health check {url.geturl()!r} is not the backend's "
                   f"port {port} and a route of the app")  # fmt: skip
    public = urlsplit(d.setting("public_url") or "")
    if public.hostname != "backend" or public.port != port:
        d.fail(f"ONI_PUBLIC_URL {public.geturl()!r} is not the backend service on port {port}")
    if d.setting("host") != "0.0.0.0":
        d.fail(f"the backend binds {d.setting('host')!r}: other containers cannot reach it")
    mounts = dict(str(v).rsplit(":", 1)[::-1] for v in backend.get("volumes", []))
    if str(d.setting("data_dir")) not in mounts:
        d.fail(f"ONI_DATA_DIR {d.setting('data_dir')} is not a volume of the backend ({mounts})")


def check_llm(d: Deployment) -> None:
    vllm = d.services.get("vllm")
    if vllm is None:
        d.fail("there is no vllm service")
        return
    argv = [*vllm.get("entrypoint", []), *vllm.get("command", [])]
    if argv[:2] != ["vllm", "serve"]:
        d.fail(f"the vllm service does not run `vllm serve`: {argv}")
        return
    port = int(option(argv, "--port") or 8000)
    expose = [int(str(p).split("/")[0]) for p in vllm.get("expose", [])]
    if port not in expose:
        d.fail(f"vllm serves on port {port} but the service exposes {expose}")
    health = urlsplit(healthcheck_url(vllm.get("healthcheck", {}).get("test", [])) or "")
    if health.port != port or health.path not in ("/health", "/v1/models"):
        d.fail(f"the vllm health check {health.geturl()!r} is not /health on port {port}")
    model = argv[2] if len(argv) > 2 else ""
    mounts = dict(str(v).split(":")[1::-1] for v in vllm.get("volumes", []))
    if not any(model.startswith(target + "/") for target in mounts):
        d.fail(f"vllm's model {model!r} is not inside a mounted folder ({sorted(mounts)})")
    if as_env(vllm.get("environment")).get("HF_HUB_OFFLINE") != "1":
        d.fail("vllm must run with HF_HUB_OFFLINE=1: nothing is downloaded at run time")
    served = option(argv, "--served-model-name")
    urls = {"backend ONI_LLM_URL": d.setting("llm_url")}
    models = {"backend ONI_LLM_MODEL": d.setting("llm_model")}
    trainer = [*d.services.get("trainer", {}).get("command", [])]
    if trainer:
        urls["trainer --llm-url"] = option(trainer, "--llm-url")
        models["trainer --llm-model"] = option(trainer, "--llm-model")
    for where, url in urls.items():
        parts = urlsplit(url or "")
        if parts.hostname != "vllm" or parts.port != port or parts.path != "/v1":
            d.fail(f"{where} {url!r} is not the vllm service's http://vllm:{port}/v1")
    for where, name in models.items():
        if name != served:
            d.fail(f"{where} {name!r} is not the name vllm serves ({served!r})")


def check_database(d: Deployment) -> None:
    postgres = d.service_env("postgres")
    url = urlsplit(d.setting("database_url") or "")
    expected = (
        "postgresql+psycopg", "postgres", 5432, postgres.get("POSTGRES_USER"),
        postgres.get("POSTGRES_PASSWORD"), "/" + postgres.get("POSTGRES_DB", ""),
    )  # fmt: skip
    found = (url.scheme, url.hostname, url.port or 5432, url.username, url.password, url.path)
    if found != expected:
        d.fail(f"ONI_DATABASE_URL is not the postgres service's database (psycopg): {found}")
    check = " ".join(d.services.get("postgres", {}).get("healthcheck", {}).get("test", []))
    if "pg_isready" not in check:
        d.fail("the postgres health check does not run pg_isready")


def check_commands(d: Deployment) -> None:
    commands = {f"{COMPOSE} {name}": s["command"] for name, s in d.services.items()
                if s.get("command") and s.get("build")}  # fmt: skip
    commands |= {f"{DOCKERFILE} {s.name} CMD": s.cmd for s in d.stages.values() if s.cmd}
    for where, argv in commands.items():
        argv = shlex.split(argv) if isinstance(argv, str) else [str(a) for a in argv]
        if argv[:1] != ["oni"]:
            d.fail(f"{where} is not an `oni` command: {argv}")
            continue
        if argv[1:] == ["--help"]:
            continue
        try:
            build_parser().parse_args(argv[1:])
        except SystemExit:
            d.fail(f"{where}: `oni` refuses {shlex.join(argv[1:])}")


def check_images(d: Deployment) -> None:
    version = d.pyproject["project"]["version"]
    requires = SpecifierSet(d.pyproject["project"]["requires-python"])
    vllm_version = vllm_pin(d.texts[VLLM_REQUIREMENTS])
    images = {f"{COMPOSE} {n}": s["image"] for n, s in d.services.items() if "image" in s}
    images |= {f"{DOCKERFILE} FROM": s.base for s in d.stages.values() if s.base not in d.stages}
    for where, image in images.items():
        name, _, tag = image.rpartition(":") if ":" in image else (image, "", "")
        if not tag or tag == "latest" or not re.search(r"\d", tag):
            d.fail(f"{where}: image {image!r} is not pinned to a version")
        elif name == "python" and tag.split("-")[0] not in requires:
            d.fail(f"{where}: {image} is not the Python pyproject requires ({requires})")
        elif name == "node":
            engines = json.loads(d.texts["frontend/package.json"])["engines"]["node"]
            if tag.split("-")[0] not in SpecifierSet(engines):
                d.fail(f"{where}: {image} is not the Node.js frontend/package.json needs")
        elif name == "vllm/vllm-openai" and tag != f"v{vllm_version}":
            d.fail(f"{where}: {image} is not {VLLM_REQUIREMENTS}'s vllm=={vllm_version}")
        elif name.startswith("oni-lab") and tag != version:
            d.fail(f"{where}: {image} is not tagged with the project's version {version}")


def check_builds_and_volumes(d: Deployment) -> None:
    declared = set(d.compose.get("volumes") or {})
    used = set()
    for name, service in d.services.items():
        build = service.get("build")
        if build and (build.get("dockerfile") != DOCKERFILE or build.get("target") not in d.stages):
            d.fail(f"{name} builds {build}: not a target of {DOCKERFILE} ({sorted(d.stages)})")
        for volume in service.get("volumes", []):
            source = str(volume).split(":")[0]
            if source.startswith((".", "/", "~")):
                continue  # a bind mount of a host folder
            used.add(source)
            if source not in declared:
                d.fail(f"{name} mounts the volume {source!r}, which is not declared")
        for dependency in service.get("depends_on", {}):
            if dependency not in d.services:
                d.fail(f"{name} depends on {dependency!r}, which is not a service")
    for volume in sorted(declared - used):
        d.fail(f"the volume {volume!r} is declared but never mounted")
    pins = set(d.pyproject["project"]["optional-dependencies"]["models"])
    for stage in d.stages.values():
        for source in stage.copy_sources:
            if not (ROOT / source).exists():
                d.fail(f"{DOCKERFILE} {stage.name} copies {source}, which is not in the repo")
        for pin in re.findall(r"--no-deps ([\w.-]+==[\w.]+)", " ".join(stage.runs)):
            if pin not in pins:
                d.fail(f"{DOCKERFILE} installs {pin}; pyproject.toml's models extra is {pins}")
        # Building the project reads the files its metadata names: they must be in the image.
        if "pyproject.toml" in stage.copy_sources:
            project = d.pyproject["project"]
            for needed in [project.get("readme"), *project.get("license-files", [])]:
                if needed and needed not in stage.copy_sources:
                    d.fail(f"{DOCKERFILE} {stage.name} builds the project without {needed}")


CHECKS = (
    check_variable_names, check_backend, check_llm, check_database, check_commands,
    check_images, check_builds_and_volumes,
)  # fmt: skip


def deployment_problems(
    texts: Mapping[str, str] | None = None, settings_cls: type[BaseSettings] = Settings
) -> list[str]:
    d = Deployment(texts or read_files(), settings_cls)
    for check in CHECKS:
        check(d)
    return d.problems


def read_files() -> dict[str, str]:
    return {name: (ROOT / name).read_text() for name in FILES}


# --- Tests ----------------------------------------------------------------------------------


def test_the_deployment_files_agree_with_the_code() -> None:
    assert deployment_problems() == []


def test_the_dockerfile_parser_reads_stages_as_docker_does() -> None:
    stages = parse_dockerfile(read_files()[DOCKERFILE])
    assert list(stages) == ["frontend", "trainer", "backend"]
    backend = stages["backend"]
    assert backend.base == "trainer" and backend.env["ONI_DATA_DIR"] == "/data"  # inherited
    assert backend.cmd == ["oni", "serve", "--no-llm"] and backend.expose == [8000]


def test_every_compose_only_variable_is_documented_in_the_env_file() -> None:
    documented = parse_env_file(read_files()[ENV_EXAMPLE])
    assert set(COMPOSE_ONLY) <= set(documented)


def test_the_install_docs_install_vllm_in_its_own_venv() -> None:
    """vLLM's torch and fastapi pins conflict with the project's: no extra of the project's venv
    may hold it, and every guide installs it with `make vllm` (requirements/vllm.txt, whose
    resolution tests/integration/test_install_resolution.py checks)."""
    texts = read_files()
    extras = tomllib.loads(texts["pyproject.toml"])["project"]["optional-dependencies"]
    assert not [p for pins in extras.values() for p in pins if p.startswith("vllm")], extras
    assert f"pip install --quiet -r {VLLM_REQUIREMENTS}" in texts["Makefile"], "no `make vllm`"
    pin = vllm_pin(texts[VLLM_REQUIREMENTS])
    for doc in INSTALL_DOCS:
        text = (ROOT / doc).read_text()
        assert ".[gpu]" not in text and "extra `gpu`" not in text, f"{doc} names the gpu extra"
        assert "make vllm" in text, f"{doc} does not say how vLLM is installed"
        for version in re.findall(r"vllm(?:==|-openai:v)(\d+(?:\.\d+)*)", text):
            assert version == pin, f"{doc} names vLLM {version}; {VLLM_REQUIREMENTS} pins {pin}"


def _renamed_settings() -> type[BaseSettings]:
    """Settings as they would be if llm_url were renamed llm_endpoint in backend/settings.py."""
    fields = {name: (f.annotation, f) for name, f in Settings.model_fields.items()}
    fields["llm_endpoint"] = fields.pop("llm_url")
    return create_model("RenamedSettings", __base__=BaseSettings, **fields)  # type: ignore[call-overload]


def test_a_setting_renamed_in_the_code_is_caught() -> None:
    problems = deployment_problems(settings_cls=_renamed_settings())
    assert any("ONI_LLM_URL is neither a backend setting" in p for p in problems), problems


BREAKAGES = {
    # name: (file, text in it, replacement, what the problems must say)
    "renamed variable": (COMPOSE, "ONI_LLM_URL:", "ONI_LLM_ENDPOINT:",
                         "ONI_LLM_ENDPOINT is neither"),
    "vllm on another port": (COMPOSE, '- --port\n      - "8000"', '- --port\n      - "8001"',
                             "is not the vllm service's http://vllm:8001/v1"),
    "backend on another port": (COMPOSE, 'ONI_PORT: "8000"', 'ONI_PORT: "8001"',
                                "listens on 8001 (ONI_PORT) but the image exposes [8000]"),
    "bad setting value": (COMPOSE, 'ONI_PORT: "8000"', 'ONI_PORT: "eighty"', "refused by Settings"),
    "public URL host": (COMPOSE, "ONI_PUBLIC_URL: http://backend:8000",
                        "ONI_PUBLIC_URL: http://127.0.0.1:8000", "ONI_PUBLIC_URL"),
    "served model name": (COMPOSE, "- --served-model-name\n      - ${ONI_LLM_MODEL}",
                          "- --served-model-name\n      - llama", "is not the name vllm serves"),
    "unknown CLI flag": (COMPOSE, '["oni", "serve", "--no-llm"]', '["oni", "serve", "--no-llms"]',
                         "`oni` refuses serve --no-llms"),
    "unknown task": (ENV_EXAMPLE, "ONI_TRAINER_TASK=score", "ONI_TRAINER_TASK=scores",
                     "`oni` refuses train"),
    "database host": (COMPOSE, "@postgres:5432/", "@db:5432/", "ONI_DATABASE_URL"),
    "latest image": (COMPOSE, "postgres:16.10-bookworm", "postgres:latest", "is not pinned"),
    "python version": (DOCKERFILE, "python:3.11.13-slim", "python:3.12.8-slim", "not the Python"),
    "vllm image version": (COMPOSE, "vllm-openai:v0.33.0", "vllm-openai:v0.34.0",
                           "is not requirements/vllm.txt's vllm==0.33.0"),
    "vllm pin": (VLLM_REQUIREMENTS, "vllm==0.33.0", "vllm==0.34.0",
                 "is not requirements/vllm.txt's vllm==0.34.0"),
    "undeclared volume": (COMPOSE, "  oni-data:\n", "  oni-dat:\n", "'oni-data', which is not"),
    "undocumented variable": (ENV_EXAMPLE, "ONI_VLLM_MAX_MODEL_LEN=8192\n", "",
                              "${ONI_VLLM_MAX_MODEL_LEN}, which .env.example does not document"),
    "license not copied": (DOCKERFILE, "COPY pyproject.toml README.md LICENSE ./",
                           "COPY pyproject.toml README.md ./", "without LICENSE"),
    "health check path": (DOCKERFILE, "8000/api/health", "8000/health", "health check"),
    "shell-form CMD": (DOCKERFILE, 'CMD ["oni", "serve", "--no-llm"]', "CMD oni serve",
                       "exec form"),
}  # fmt: skip


@pytest.mark.parametrize("breakage", sorted(BREAKAGES))
def test_a_broken_copy_is_caught(breakage: str) -> None:
    name, old, new, expected = BREAKAGES[breakage]
    texts = read_files()
    assert old in texts[name], f"the breakage no longer applies to {name}"
    texts[name] = texts[name].replace(old, new)
    try:
        problems = deployment_problems(texts)
    except ValueError as err:  # a parse error is a catch too
        problems = [str(err)]
    assert any(expected in p for p in problems), problems
