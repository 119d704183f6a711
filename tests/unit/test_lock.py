"""The venv is what the lock files say (requirements/make_lock.py wrote them; `make install`
installs from them): a pin changed or a dependency added in pyproject.toml without `make lock`
fails here, since pip then installs a version, or a package, the lock does not hold."""

import re
from importlib.metadata import distribution, distributions
from pathlib import Path

from packaging.requirements import Requirement
from packaging.utils import canonicalize_name

ROOT = Path(__file__).resolve().parents[2]
LOCKS = [ROOT / "requirements" / "lock.txt", ROOT / "requirements" / "data-lock.txt"]
UNLOCKED = {"oni-lab", "llama-cpp-python", "torch"}  # requirements/make_lock.py says why
PIN = re.compile(r"^(?P<name>[A-Za-z0-9_.-]+)==(?P<version>\S+) \\$", re.M)


def locked() -> dict[str, str]:
    pins = [m for lock in LOCKS for m in PIN.finditer(lock.read_text())]
    return {canonicalize_name(m["name"]): m["version"] for m in pins}


def test_every_locked_package_is_installed_at_its_version() -> None:
    installed = {canonicalize_name(d.metadata["Name"]): d.version for d in distributions()}
    lock = locked()
    assert len(lock) > 100
    assert {name: installed.get(name) for name in lock} == lock


def test_every_dependency_of_the_project_is_locked() -> None:
    """oni-lab[dev,llm]'s requirements, and theirs in turn, as the installed metadata says."""
    lock, seen = locked(), set()
    todo = [(req, {"dev", "llm"}) for req in distribution("oni-lab").requires or []]
    while todo:
        req, extras = todo.pop()
        requirement = Requirement(req)
        if requirement.marker and not any(
            requirement.marker.evaluate({"extra": extra}) for extra in extras or {""}
        ):
            continue
        name = canonicalize_name(requirement.name)
        if name in seen:
            continue
        seen.add(name)
        assert name in lock or name in UNLOCKED, f"{name} is a dependency the lock lacks"
        wanted = requirement.extras or set()
        todo += [(r, wanted) for r in distribution(name).requires or []]
    assert {"torch", "fastapi", "sample-factory", "pytest"} <= seen
