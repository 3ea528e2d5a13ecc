"""Which install made a file: the versions of the libraries that decide its numbers.

MuJoCo's version changes the simulated effects (11 of 18 effects differed between 4.0.1
and 4.1.0), and torch, numpy, scikit-learn and scipy decide the fitted models and the
statistics. Every store, models folder, experiment folder and report records
:func:`library_versions`, so that a number can be traced to the install that made it.

>>> versions = library_versions()
>>> sorted(versions) == sorted(DECIDING_LIBRARIES)
True
"""

from __future__ import annotations

import subprocess
from importlib import metadata
from pathlib import Path

from latentim import __version__
from latentim.errors import DataError

# distribution name -> why it decides numbers (shown nowhere; kept for the reader)
DECIDING_LIBRARIES: dict[str, str] = {
    "mujoco": "the simulated effects and depth images",
    "numpy": "sampling, scaling, every array operation",
    "torch": "the autoencoder, the VAE and the forward models",
    "scikit-learn": "the GMM regions and KNN experts",
    "scipy": "the statistics",
}

PROVENANCE_KEY = "libraries"


def library_versions() -> dict[str, str]:
    """``{distribution: version}`` for every library in :data:`DECIDING_LIBRARIES`."""
    out: dict[str, str] = {}
    for name in DECIDING_LIBRARIES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


def _git(*args: str) -> str:
    """``git ARGS`` in the package's folder: its stdout, or "" (no git, no checkout)."""
    try:
        return subprocess.run(
            ["git", *args],
            cwd=Path(__file__).parent,
            capture_output=True,
            text=True,
            timeout=5,
            check=False,
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return ""


FROM_A_WHEEL = "installed from a wheel"


def code_commit() -> str:
    """The git commit latentim runs from (``+modified`` if its files differ from it), or
    :data:`FROM_A_WHEEL` when it is not a checkout's ``src/latentim``.

    An installed package may lie inside some other repository (a virtualenv in a clone):
    only a folder that git tracks as ``src/latentim`` is a checkout of this code.
    """
    if _git("ls-files", "--full-name", "__init__.py") != "src/latentim/__init__.py":
        return FROM_A_WHEEL
    sha = _git("rev-parse", "--short", "HEAD")
    if not sha:
        return FROM_A_WHEEL
    return f"{sha}+modified" if _git("status", "--porcelain", "--", ".") else sha


def code_provenance() -> dict[str, str]:
    """``{"version": ..., "commit": ...}``: what ``experiment.yaml`` records of latentim."""
    return {"version": __version__, "commit": code_commit()}


def code_version() -> str:
    """latentim's version, plus the git commit when run from a checkout."""
    commit = code_commit()
    return __version__ if commit == FROM_A_WHEEL else f"{__version__}+{commit}"


# The MuJoCo of every documented number (requirements.lock's pin; a test keeps them equal).
DOCUMENTED_MUJOCO = "4.0.1"


def other_mujoco_note() -> str | None:
    """One line when the installed MuJoCo is not :data:`DOCUMENTED_MUJOCO`, else None.

    The effects differ between MuJoCo versions (186 of the demo's 288 interactions under
    4.1.0), and with them every number after the collection.
    """
    ours = library_versions()["mujoco"]
    if ours == DOCUMENTED_MUJOCO:
        return None
    return (
        f"MuJoCo {ours} is installed; the documented numbers were made with MuJoCo "
        f"{DOCUMENTED_MUJOCO}, and the simulated effects differ between versions. For the "
        f'same numbers: pip install "mujoco=={DOCUMENTED_MUJOCO}" (or "latentim[exact]" '
        "for every library the lock pins)"
    )


def check_same_mujoco(recorded: dict[str, str] | None, what: str, *, allow: bool) -> None:
    """Refuse to extend or reuse ``what`` (a store, a models folder) made under another MuJoCo.

    ``recorded`` is the ``libraries`` attribute written when ``what`` was made; ``None``
    (made before versions were recorded) is accepted. ``allow=True`` is the user's explicit
    override (``--allow-version-mismatch``).
    """
    if recorded is None or allow:
        return
    theirs = recorded.get("mujoco")
    ours = library_versions()["mujoco"]
    if theirs is not None and theirs != ours:
        raise DataError(
            f"{what} was made with MuJoCo {theirs}, this install has MuJoCo {ours}; the effects "
            "would differ. Install the locked versions (`make venv`), or pass "
            "--allow-version-mismatch to use it anyway"
        )
