"""What a run is (RunSpec), what it produced (RunRecord), and the data it explores."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from latentim.config.exploration import ExplorationConfig, check_epsilon
from latentim.contract import PROBE_METRICS, labels_key
from latentim.errors import DataError
from latentim.exploration.decomposition import ProbeDecomposition

__all__ = [
    "N_ACTION",
    "N_EFFECT",
    "N_STATE",
    "PROBE_METRICS",
    "ExplorationData",
    "RunRecord",
    "RunSpec",
    "labels_key",
    "probe_schedule",
]

N_STATE, N_ACTION, N_EFFECT = 8, 5, 5


def _config_default(name: str) -> Any:
    """The config's default of ``exploration.<name>``: the one place it is written."""
    return ExplorationConfig.model_fields[name].default


@dataclass(frozen=True)
class RunSpec:
    """One exploration run: its region former, strategy and the loop's sizes.

    :meth:`from_config` takes the loop's sizes (theta, K, kappa, steps) from a config;
    left out here, they are the config's defaults (the thesis's values).
    """

    run_id: int
    method: str
    strategy: str
    epsilon: float
    n_regions: int
    seed: int
    sgs_region: int = -1  # the region SGS explores; -1: the run is no SGS run
    theta: int = _config_default("theta")
    K: int = _config_default("K")
    kappa: int = _config_default("kappa")
    steps: int = _config_default("steps")
    grid: str = "custom"

    @classmethod
    def from_config(
        cls,
        config: ExplorationConfig,
        run_id: int,
        method: str,
        strategy: str,
        epsilon: float,
        n_regions: int,
        seed: int,
        sgs_region: int = -1,
        grid: str = "custom",
    ) -> RunSpec:
        """A run of ``config``'s loop (its theta, K, kappa and steps)."""
        return cls(
            run_id=run_id,
            method=method,
            strategy=strategy,
            epsilon=epsilon,
            n_regions=n_regions,
            seed=seed,
            sgs_region=sgs_region,
            theta=config.theta,
            K=config.K,
            kappa=config.kappa,
            steps=config.steps,
            grid=grid,
        )

    def __post_init__(self) -> None:
        if self.theta < 1:
            raise ValueError(f"run {self.run_id}: theta = {self.theta} must be >= 1")
        check_epsilon(self.epsilon)
        if self.kappa < 1 or self.K % self.kappa != 0:
            raise ValueError(
                f"run {self.run_id}: K = {self.K} is not a multiple of kappa = {self.kappa}"
            )
        if self.strategy == "sgs" and not 0 <= self.sgs_region < self.n_regions:
            raise ValueError(
                f"run {self.run_id}: sgs_region = {self.sgs_region} "
                f"is not in 0..{self.n_regions - 1}"
            )

    @property
    def n_boot(self) -> int:
        """Bootstrap records per forward model, K / kappa."""
        return self.K // self.kappa

    @property
    def labels_key(self) -> str:
        """The label array of this run's regions in the inputs (``labels_<method>_k<K>``)."""
        return labels_key(self.method, self.n_regions)


@dataclass
class ExplorationData:
    """The scaled interactions: x = (state, action) [N, 13], y = effect [N, 5], in [0, 1].

    ``effect_min``/``effect_max`` undo the effect scaling (physical = min + y * (max - min),
    metres for dx, dy, dz); ``labels`` maps ``labels_<method>_k<K>`` to region labels [N];
    ``routed`` maps the same keys to the (S, A)-routed labels [N] of the fit's
    ``routing.npz`` (latentim.fit.routing), where the models folder has them.
    """

    x: np.ndarray
    y: np.ndarray
    effect_min: np.ndarray
    effect_max: np.ndarray
    labels: dict[str, np.ndarray] = field(default_factory=dict)
    routed: dict[str, np.ndarray] = field(default_factory=dict)

    def __post_init__(self) -> None:
        n = len(self.x)
        if self.x.ndim != 2 or self.x.shape[1] != N_STATE + N_ACTION:
            raise DataError(f"inputs: state+action has shape {self.x.shape}, expected [N, 13]")
        if self.y.shape != (n, N_EFFECT):
            raise DataError(f"inputs: effect has shape {self.y.shape}, expected [{n}, 5]")
        for name, arr in (("state/action", self.x), ("effect", self.y)):
            if not np.isfinite(arr).all():
                bad = int((~np.isfinite(arr)).any(axis=1).sum())
                raise DataError(f"inputs: {name} has {bad} rows with NaN/inf; refit the inputs")
        self.x = np.ascontiguousarray(self.x, dtype=np.float32)
        self.y = np.ascontiguousarray(self.y, dtype=np.float32)
        self.effect_min = np.asarray(self.effect_min, dtype=np.float64)
        self.effect_max = np.asarray(self.effect_max, dtype=np.float64)
        if self.effect_min.shape != (N_EFFECT,) or self.effect_max.shape != (N_EFFECT,):
            raise DataError("inputs: effect_min and effect_max must have 5 values each")

    def empty_regions(self, key: str, n_regions: int) -> list[int]:
        """The regions of ``key`` without points; raises DataError on unusable labels."""
        return [m for m, p in enumerate(self._points(key, n_regions)) if len(p) == 0]

    def region_points(self, key: str, n_regions: int) -> list[np.ndarray]:
        """Global indices of each region's points; raises DataError on unusable labels."""
        points = self._points(key, n_regions)
        empty = [m for m, p in enumerate(points) if len(p) == 0]
        if empty:
            raise DataError(
                f"inputs: {key}: region(s) {empty} have no points; "
                "refit with fewer regions or another region former"
            )
        return points

    def routed_points(self, key: str, n_regions: int) -> list[np.ndarray] | None:
        """Global indices of the points routed to each region; None without routing."""
        if key not in self.routed:
            return None
        routed = np.asarray(self.routed[key])
        if routed.shape != (len(self.x),):
            raise DataError(
                f"routing: {key} has shape {routed.shape} but there are {len(self.x)} interactions"
            )
        if len(routed) and (routed.min() < 0 or routed.max() >= n_regions):
            raise DataError(
                f"routing: {key} has labels in {routed.min()}..{routed.max()}, "
                f"expected 0..{n_regions - 1}; refit the models"
            )
        return [np.flatnonzero(routed == m) for m in range(n_regions)]

    def _points(self, key: str, n_regions: int) -> list[np.ndarray]:
        if key not in self.labels:
            known = ", ".join(sorted(self.labels)) or "none"
            raise DataError(f"inputs: no label array {key!r}; available: {known}")
        labels = np.asarray(self.labels[key])
        if labels.shape != (len(self.x),):
            raise DataError(
                f"inputs: {key} has shape {labels.shape} but there are {len(self.x)} interactions"
            )
        if len(labels) and (labels.min() < 0 or labels.max() >= n_regions):
            raise DataError(
                f"inputs: {key} has labels in {labels.min()}..{labels.max()}, "
                f"expected 0..{n_regions - 1}"
            )
        return [np.flatnonzero(labels == m) for m in range(n_regions)]


@dataclass
class RunRecord:
    """Everything a run records. Rows of ``errors``/``lp``/``n_train`` are global steps:
    0..n_boot-1 are bootstrap batches, n_boot + s is exploration step s."""

    spec: RunSpec
    chosen: np.ndarray  # [n_boot + steps] region, -1 for bootstrap rows (all regions)
    errors: np.ndarray  # [n_boot + steps, n_regions], NaN where not recorded
    lp: np.ndarray  # [n_boot + steps, n_regions], the LP when the step's choice was made
    n_train: np.ndarray  # [n_boot + steps, n_regions], training-set size after the step
    probe_steps: np.ndarray  # [P] exploration steps done when probed (0 = after bootstrap)
    probes: np.ndarray  # [P, n_regions, len(PROBE_METRICS)]
    n_points: np.ndarray  # [n_regions]
    exhausted: np.ndarray  # [n_regions] bool: all points were taken at some step
    # the probes beside the thesis's (exploration.decomposed_probes), or None when off
    decomposition: ProbeDecomposition | None = None

    def weighted_mse(self) -> np.ndarray:
        """Sum(n_points * mse) / sum(n_points) at every probe (Section 8.2)."""
        w = self.n_points.astype(np.float64)
        return np.asarray(self.probes[:, :, 0] @ w / w.sum())


def probe_schedule(steps: int, every: int) -> np.ndarray:
    """Probe times: 0 (after bootstrapping), every ``every`` steps, and ``steps`` (the end)."""
    return np.unique(np.r_[np.arange(0, steps + 1, every), steps])
