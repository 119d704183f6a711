"""NetHack's clock, set to a fixed day (oni_core.clocks names them) so that a seed is the same
game on every day (docs/trainer.md, "NetHack's clock"). NLE 1.0.0, which Sample Factory 2.1.1's
gymnasium<1 pins, has no switch for it (NLE 1.3.0's ``fix_moon_phase`` needs gymnasium 1.2).

So each process gets a copy of NLE's libnethack.so in which NetHack's ``time()`` is
``oni_nethack_time`` of a small library of ours (nethack_clock.c, compiled once per machine) and
``localtime()`` is ``gmtime()``: the game's date is the one chosen, in UTC whatever the host's
time zone. NLE copies the library it is pointed at for each game, so pointing it at the copy is
all it takes; nothing else in the process reads the changed clock. ``host`` leaves NLE's own
library, and with it the host's clock and zone.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import shutil
import subprocess
import sys
import tempfile
import threading
from pathlib import Path

import nle.nethack.nethack as nle_nethack

from oni_core.clocks import clock_epoch

_SOURCE = Path(__file__).with_name("nethack_clock.c")
_ORIGINAL = Path(nle_nethack.DLPATH)
# Their libc symbol versions are cleared first: renamed, the references would still ask for
# GLIBC_2.2.5, which our library does not define.
_RENAMES = {"time": "oni_nethack_time", "localtime": "gmtime"}

_lock = threading.Lock()
_built: Path | None = None


class ClockError(RuntimeError):
    """The pinned clock's library could not be built (no C compiler, no patchelf)."""


def use_clock(clock: str) -> None:
    """Make every NetHack this process starts from now on read ``clock`` (one of
    ``oni_core.clocks.CLOCKS``).

    Games already running read it too from their next look at the clock: the clock is the
    process's, not a game's."""
    epoch = clock_epoch(clock)
    with _lock:
        if epoch is None:
            nle_nethack.DLPATH = str(_ORIGINAL)
            return
        directory = _build()
        # The same path as the copy's DT_NEEDED entry: the loader hands back the library the
        # NetHack copies use, so this sets their clock.
        shim = ctypes.CDLL(str(directory / "libonitime.so"))
        shim.oni_nethack_clock_set(ctypes.c_longlong(epoch))
        nle_nethack.DLPATH = str(directory / "libnethack.so")


def _build() -> Path:
    """The directory holding the patched libnethack.so and libonitime.so, built on first use.

    Named by a hash of what goes into it, so a new NLE or a changed shim builds anew; built in a
    temporary directory and renamed into place, so rollout workers starting at once never see a
    half-built one."""
    global _built
    if _built is not None:
        return _built
    digest = hashlib.sha256(_ORIGINAL.read_bytes() + _SOURCE.read_bytes())
    final = _cache_root() / digest.hexdigest()[:16]
    if not (final / "libnethack.so").exists():
        final.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory(dir=final.parent) as tmp:
            work = Path(tmp) / "build"
            work.mkdir()
            _compile_and_patch(work, shim_path=final / "libonitime.so")
            try:
                work.rename(final)
            except OSError:
                if not (final / "libnethack.so").exists():  # not a concurrent build's win
                    raise
    _built = final
    return final


def _compile_and_patch(work: Path, shim_path: Path) -> None:
    compiler = shutil.which("cc") or shutil.which("gcc")
    patchelf = _tool("patchelf")
    if compiler is None or patchelf is None:
        missing = "a C compiler (cc)" if compiler is None else "patchelf (`make install`)"
        raise ClockError(
            f"fixing NetHack's clock needs {missing} once per machine; "
            "--nethack-clock host runs on the host's clock instead"
        )
    _run([compiler, "-O2", "-shared", "-fPIC", "-o", str(work / "libonitime.so"), str(_SOURCE)])
    library = work / "libnethack.so"
    shutil.copyfile(_ORIGINAL, library)
    renames = work / "renames"
    renames.write_text("".join(f"{old} {new}\n" for old, new in _RENAMES.items()))
    clear = [arg for name in _RENAMES for arg in ("--clear-symbol-version", name)]
    _run([patchelf, *clear, str(library)])
    _run([patchelf, "--rename-dynamic-symbols", str(renames), str(library)])
    # An absolute path: NLE loads a copy of the library from /proc/self/fd, where no $ORIGIN is.
    _run([patchelf, "--add-needed", str(shim_path), str(library)])


def _tool(name: str) -> str | None:
    """A console script of this venv (patchelf's wheel puts it there), else one on PATH."""
    beside = Path(sys.executable).parent / name
    return str(beside) if beside.exists() else shutil.which(name)


def _run(command: list[str]) -> None:
    done = subprocess.run(command, capture_output=True, text=True, timeout=120)
    if done.returncode != 0:
        raise ClockError(f"{' '.join(command)} failed: {done.stderr.strip()}")


def _cache_root() -> Path:
    """The user's cache directory, else the temporary one (a container's home may be read-only)."""
    home = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    root = home / "oni-lab" / "nethack-clock"
    try:
        root.mkdir(parents=True, exist_ok=True)
    except OSError:
        return Path(tempfile.gettempdir()) / "oni-lab" / "nethack-clock"
    return root
