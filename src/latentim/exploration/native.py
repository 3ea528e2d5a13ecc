"""The fused C training kernel (``fused_mlp.c``): compiled on first use, cached, bound by ctypes.

The lockstep engine trains its forward models with this kernel when a C compiler is at
hand (``exploration.engine_kernel``: ``auto`` or ``native``), and with batched torch
matmuls otherwise. The kernel is compiled for the machine it runs on (``-march=native``)
into ``$LATENTIM_CACHE_DIR`` (default ``~/.cache/latentim``), under a name that hashes the
source, the flags, the compiler and the CPU, so that nodes of a cluster with different CPUs
sharing a home directory each get their own build.

A library is loaded only from a trusted cache (:func:`trusted_folder`: the folder and the
library are the user's and writable by nobody else, as ssh and pip check), and only when
its SHA-256 matches the one recorded beside it when it was built (``<name>.sha256``):
anything else at that name (planted, truncated, from an older version) is rebuilt, never
loaded; an untrusted folder is refused with one line (``auto`` then trains with torch).

>>> try:
...     kernel_lanes = load_kernel().lanes
... except NativeKernelUnavailable:  # no C compiler at hand: the torch path is used
...     kernel_lanes = 8
>>> kernel_lanes in (8, 16)
True
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import platform
import shutil
import stat
import subprocess
import sys
from dataclasses import dataclass
from functools import cache
from importlib import resources
from pathlib import Path

import numpy as np

from latentim.atomic import atomic_path, atomic_write
from latentim.errors import LatentIMError

SOURCE = "fused_mlp.c"
# Tried in order: the first that compiles is kept.
FLAG_SETS = (
    ["-O3", "-march=native", "-fno-math-errno"],
    ["-O3", "-mcpu=native", "-fno-math-errno"],
    ["-O3", "-fno-math-errno"],
)


class NativeKernelUnavailable(LatentIMError):
    """No C compiler could build the kernel, or it cannot train this model size."""


def cache_dir() -> Path:
    """Where compiled kernels are kept: ``$LATENTIM_CACHE_DIR`` or ``~/.cache/latentim``."""
    root = os.environ.get("LATENTIM_CACHE_DIR")
    return Path(root) if root else Path.home() / ".cache" / "latentim"


def _compiler() -> str | None:
    for name in (os.environ.get("CC"), "cc", "gcc", "clang"):
        if name and shutil.which(name):
            return name
    return None


def _cpu_signature() -> str:
    """What ``-march=native`` depends on: the CPU model and its feature flags."""
    try:
        text = Path("/proc/cpuinfo").read_text()
        lines = [ln for ln in text.splitlines() if ln.startswith(("model name", "flags"))]
        return "\n".join(sorted(set(lines)))
    except OSError:
        return f"{platform.machine()} {platform.processor()}"


def _untrusted(path: Path, st: os.stat_result) -> str | None:
    """Why another user could change what is at ``path``; None when only we can."""
    if hasattr(os, "getuid") and st.st_uid != os.getuid():
        return f"{path} is owned by uid {st.st_uid}, not by you (uid {os.getuid()})"
    if st.st_mode & (stat.S_IWGRP | stat.S_IWOTH):
        return (
            f"{path} is writable by group or others (mode {stat.S_IMODE(st.st_mode):o}); "
            f"run `chmod go-w {path}` or set LATENTIM_CACHE_DIR to a private folder"
        )
    return None


def trusted_folder() -> Path:
    """The kernels folder, created private (0700) if missing; NativeKernelUnavailable when
    it, or the cache folder above it, is not the user's own or others may write to it:
    whoever can write there could plant a library whose constructor runs in our process."""
    folder = cache_dir() / "kernels"
    try:
        folder.mkdir(parents=True, exist_ok=True, mode=0o700)
        for path in (folder.parent, folder):
            reason = _untrusted(path, path.stat())
            if reason is not None:
                raise NativeKernelUnavailable(f"untrusted kernel cache: {reason}")
    except OSError as exc:
        raise NativeKernelUnavailable(
            f"cannot use {folder} ({exc.strerror}); set LATENTIM_CACHE_DIR"
        ) from exc
    return folder


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _sidecar(path: Path) -> Path:
    return path.with_name(path.name + ".sha256")


def _verified(path: Path) -> bool:
    """Whether ``path`` is a plain file of ours, writable only by us, whose SHA-256 is the
    one recorded when we built it. Checked before every load: dlopen runs a library's
    constructors, and a truncated one is mapped past its end (SIGBUS), so nothing else
    may reach ctypes."""
    try:
        st = path.lstat()
        if not stat.S_ISREG(st.st_mode) or _untrusted(path, st) is not None:
            return False
        recorded = _sidecar(path).read_text().strip()
        return recorded == _sha256(path)
    except (OSError, UnicodeDecodeError):
        return False


def _compile(cc: str, source: Path, flags: list[str], out: Path) -> str | None:
    """Build ``out`` and record its SHA-256 beside it; None on success, else the
    compiler's last line."""
    failed: str | None = None
    try:
        # Both atomic: concurrent workers never load a half-written file. A worker that
        # reads the library of one build and the digest of another rebuilds: no harm.
        with atomic_path(out) as tmp:
            tmp.touch()  # an unwritable cache says so, not as the compiler's last line
            cmd = [cc, *flags, "-shared", "-fPIC", "-o", str(tmp), str(source), "-lm"]
            try:
                proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
            except (OSError, subprocess.TimeoutExpired) as exc:
                failed = str(exc)
                raise _NotBuilt from None
            if proc.returncode != 0:
                lines = (proc.stderr or proc.stdout).strip().splitlines()
                failed = lines[-1] if lines else f"exit code {proc.returncode}"
                raise _NotBuilt
            digest = _sha256(tmp)
        atomic_write(_sidecar(out), digest + "\n")
    except _NotBuilt:
        return failed
    except OSError as exc:
        return f"cannot write to {out.parent} ({exc.strerror}); set LATENTIM_CACHE_DIR"
    return None


class _NotBuilt(Exception):
    """The compiler failed; _compile returns its reason."""


@dataclass(frozen=True)
class FusedKernel:
    """The loaded kernel: ``train`` runs whole training steps of many models in place."""

    library: ctypes.CDLL
    path: Path
    lanes: int

    @property
    def build(self) -> str:
        """Which build this is: the cached library's name, a hash of the source, the
        flags, the compiler and the CPU (``fused_mlp-<16 hex digits>``)."""
        return self.path.stem

    def require(self, hidden_units: int) -> None:
        """Raise NativeKernelUnavailable unless the kernel can train this hidden width."""
        if hidden_units % self.lanes != 0:
            raise NativeKernelUnavailable(
                f"hidden_units = {hidden_units} is not a multiple of {self.lanes} "
                "(the kernel's vector width)"
            )

    def train(
        self,
        params: np.ndarray,
        exp_avg: np.ndarray,
        exp_avg_sq: np.ndarray,
        steps: np.ndarray,
        models: np.ndarray,
        x1: np.ndarray,
        y: np.ndarray,
        orders: np.ndarray,
        order_offsets: np.ndarray,
        sizes: np.ndarray,
        *,
        epochs: int,
        batch_size: int,
        hidden_units: int,
        lr: float,
        beta1: float,
        beta2: float,
        eps: float,
    ) -> None:
        """Train ``models`` (rows of params/exp_avg/exp_avg_sq, updated in place).

        Model ``models[u]`` does ``epochs`` epochs over the points
        ``orders[order_offsets[u] : order_offsets[u] + epochs * sizes[u]]`` (epoch by epoch),
        minibatches of ``batch_size``; ``steps[models[u]]`` counts its Adam steps.
        """
        for name, arr, dtype in (
            ("params", params, np.float32),
            ("exp_avg", exp_avg, np.float32),
            ("exp_avg_sq", exp_avg_sq, np.float32),
            ("x1", x1, np.float32),
            ("y", y, np.float32),
            ("steps", steps, np.int64),
        ):
            if arr.dtype != dtype or not arr.flags.c_contiguous:
                raise ValueError(f"{name} must be a C-contiguous {np.dtype(dtype)} array")
        if params.shape != exp_avg.shape or params.shape != exp_avg_sq.shape:
            raise ValueError("params and the Adam moments must have the same shape")
        _check_shapes(params, x1, hidden_units)
        if batch_size < 1 or epochs < 0:
            raise ValueError(f"batch_size = {batch_size} and epochs = {epochs}: need >= 1, >= 0")
        if y.shape != (len(x1), 5):
            raise ValueError(f"y has shape {y.shape}, expected ({len(x1)}, 5)")
        if len(steps) != len(params):
            raise ValueError(f"steps has {len(steps)} entries for {len(params)} models")
        index = [
            np.ascontiguousarray(a, dtype=np.int64) for a in (models, orders, order_offsets, sizes)
        ]
        if len(index[0]) and (index[0].min() < 0 or index[0].max() >= len(params)):
            raise ValueError("model index out of range")
        if len(orders) and (index[1].min() < 0 or index[1].max() >= len(x1)):
            raise ValueError("point index out of range")
        if len(index[0]) and (
            not len(index[2]) == len(index[3]) == len(index[0])
            or (index[2] + epochs * index[3]).max() > len(orders)
            or index[3].min() < 0
        ):
            raise ValueError("order_offsets and sizes must give each model a slice of orders")
        ptr = [a.ctypes.data for a in (params, exp_avg, exp_avg_sq, steps, index[0])]
        rc = self.library.latentim_train_models(
            *ptr,
            len(index[0]),
            params.shape[1],
            x1.ctypes.data,
            y.ctypes.data,
            index[1].ctypes.data,
            index[2].ctypes.data,
            index[3].ctypes.data,
            epochs,
            batch_size,
            hidden_units,
            lr,
            beta1,
            beta2,
            eps,
        )
        self._check(rc, hidden_units)

    def predict(
        self,
        params: np.ndarray,
        models: np.ndarray,
        x1: np.ndarray,
        rows: np.ndarray,
        hidden_units: int,
    ) -> np.ndarray:
        """[len(models), n, 5]: each model's predictions for the points ``rows``.

        ``rows``: [n] point indices shared by all models, or [len(models), n], one row each.
        """
        for name, arr in (("params", params), ("x1", x1)):
            if arr.dtype != np.float32 or not arr.flags.c_contiguous:
                raise ValueError(f"{name} must be a C-contiguous float32 array")
        _check_shapes(params, x1, hidden_units)
        models = np.ascontiguousarray(models, dtype=np.int64)
        rows = np.ascontiguousarray(rows, dtype=np.int64)
        if rows.ndim == 2 and len(rows) != len(models):
            raise ValueError(f"rows has {len(rows)} rows for {len(models)} models")
        if rows.size and (rows.min() < 0 or rows.max() >= len(x1)):
            raise ValueError("point index out of range")
        if len(models) and (models.min() < 0 or models.max() >= len(params)):
            raise ValueError("model index out of range")
        n = rows.shape[-1]
        out = np.empty((len(models), n, 5), dtype=np.float32)
        rc = self.library.latentim_predict(
            params.ctypes.data,
            models.ctypes.data,
            len(models),
            params.shape[1],
            x1.ctypes.data,
            rows.ctypes.data,
            n,
            n if rows.ndim == 2 else 0,
            hidden_units,
            out.ctypes.data,
        )
        self._check(rc, hidden_units)
        return out

    def _check(self, rc: int, hidden_units: int) -> None:
        if rc == -1:  # the C side's own shape check: only the vector width can fail here
            self.require(hidden_units)
        if rc != 0:
            raise MemoryError("the fused kernel could not allocate its scratch memory")


def _check_shapes(params: np.ndarray, x1: np.ndarray, hidden_units: int) -> None:
    """The C code trusts these shapes: a mismatch would read past the arrays."""
    if params.ndim != 2 or params.shape[1] != 19 * hidden_units + 5:
        raise ValueError(
            f"params has shape {params.shape}; {hidden_units} hidden units need rows of "
            f"{19 * hidden_units + 5} (W1 and b1 [14, H], W2 transposed [5, H], b2 [5])"
        )
    if x1.ndim != 2 or x1.shape[1] != 14:
        raise ValueError(f"x1 has shape {x1.shape}; expected [points, 14] (13 inputs and a 1)")


def _bind(path: Path) -> FusedKernel:
    lib = ctypes.CDLL(str(path))
    p, i64, c_int, dbl = ctypes.c_void_p, ctypes.c_int64, ctypes.c_int, ctypes.c_double
    fn = lib.latentim_train_models
    fn.argtypes = [p, p, p, p, p, i64, i64, p, p, p, p, p, c_int, c_int, c_int, dbl, dbl, dbl, dbl]
    fn.restype = c_int
    pred = lib.latentim_predict
    pred.argtypes = [p, p, i64, i64, p, p, i64, i64, c_int, p]
    pred.restype = c_int
    lib.latentim_vector_lanes.restype = c_int
    return FusedKernel(lib, path, int(lib.latentim_vector_lanes()))


def load_kernel() -> FusedKernel:
    """Compile (once per machine and source version) and load the kernel.

    Raises NativeKernelUnavailable with the reason when no compiler can build it. Success
    and failure are both remembered for the life of the process (``forget_kernel`` clears
    that), so that a grid of many shards tries a missing or broken compiler once.
    """
    result = _kernel_or_reason()
    if isinstance(result, NativeKernelUnavailable):
        raise NativeKernelUnavailable(str(result))
    return result


def forget_kernel() -> None:
    """Forget the loaded kernel or the failure to build it (after installing a compiler)."""
    _kernel_or_reason.cache_clear()


@cache
def _kernel_or_reason() -> FusedKernel | NativeKernelUnavailable:
    try:
        return _build_and_load()
    except NativeKernelUnavailable as exc:
        return exc


def _build_and_load() -> FusedKernel:
    source_ref = resources.files("latentim.exploration") / SOURCE
    with resources.as_file(source_ref) as source:
        text = source.read_bytes()
        cc = _compiler()
        if cc is None:
            raise NativeKernelUnavailable("no C compiler found (tried $CC, cc, gcc, clang)")
        version = subprocess.run([cc, "--version"], capture_output=True, text=True).stdout
        folder = trusted_folder()
        errors = []
        for flags in FLAG_SETS:
            key = hashlib.sha256(
                b"\0".join(
                    [text, " ".join(flags).encode(), version.encode(), _cpu_signature().encode()]
                )
            ).hexdigest()[:16]
            suffix = ".dylib" if sys.platform == "darwin" else ".so"
            path = folder / f"fused_mlp-{key}{suffix}"
            error = None
            # Missing, planted, damaged or unrecorded: rebuild. A second try covers another
            # worker renaming its own build in between our library and our digest.
            for attempt in range(3):
                if _verified(path):
                    break
                if attempt == 2:
                    error = f"{path} kept changing while it was being built"
                    break
                error = _compile(cc, source, flags, path)
                if error is not None:
                    break
            if error is not None:
                errors.append(f"{cc} {' '.join(flags)}: {error}")
                continue
            try:
                return _bind(path)
            except OSError as exc:
                errors.append(f"loading {path}: {exc}")
        raise NativeKernelUnavailable("; ".join(errors))
