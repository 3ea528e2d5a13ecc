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


def code_version() -> str:
    """latentim's version, plus the git commit when run from a checkout."""
    try:
        sha = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"],
            cwd=Path(__file__).parent,
            capture_output=True,
            text=True,
            timeout=5,
            check=False,
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        sha = ""
    return f"{__version__}+{sha}" if sha else __version__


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
