"""Per-feature min-max scaling to [0, 1] of the state, action and effect vectors.

The VAE's sigmoid output and binary cross-entropy loss (Section 6.3) need inputs in
[0, 1]; the forward models and the region formers read the same scaled features, so
one fitted scaler is saved with the models and applied the same way everywhere.

>>> import numpy as np
>>> s = MinMaxScaling.fit(np.array([[0.0, 10.0], [2.0, 30.0]]))
>>> s.transform(np.array([[1.0, 20.0]])).tolist()
[[0.5, 0.5]]
>>> s.inverse(np.array([[0.5, 0.5]])).tolist()
[[1.0, 20.0]]
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from latentim.errors import DataError


@dataclass(frozen=True)
class MinMaxScaling:
    """x_scaled = (x - minimum) / span per feature; a constant feature gets span 1 (maps to 0)."""

    minimum: np.ndarray
    maximum: np.ndarray
    clip: bool = True

    @classmethod
    def fit(cls, x: np.ndarray, clip: bool = True, name: str = "features") -> MinMaxScaling:
        """Fit on ``x`` [N, D] (N >= 1, finite)."""
        x = np.asarray(x, dtype=np.float64)
        if x.ndim != 2 or x.shape[0] == 0:
            raise DataError(f"scaling of {name}: need a non-empty [N, D] array, got {x.shape}")
        if not np.all(np.isfinite(x)):
            raise DataError(f"scaling of {name}: contains NaN or inf values")
        return cls(minimum=x.min(axis=0), maximum=x.max(axis=0), clip=clip)

    @property
    def span(self) -> np.ndarray:
        span = self.maximum - self.minimum
        return np.where(span > 0, span, 1.0)

    def transform(self, x: np.ndarray) -> np.ndarray:
        """[N, D] -> [N, D] float32 in [0, 1] (clipped when ``clip``)."""
        out = (np.asarray(x, dtype=np.float64) - self.minimum) / self.span
        if self.clip:
            out = np.clip(out, 0.0, 1.0)
        return out.astype(np.float32)

    def inverse(self, x_scaled: np.ndarray) -> np.ndarray:
        """[N, D] scaled -> physical units (float64)."""
        return self.minimum + np.asarray(x_scaled, dtype=np.float64) * self.span

    def to_arrays(self, prefix: str) -> dict[str, np.ndarray]:
        return {f"{prefix}_min": self.minimum, f"{prefix}_max": self.maximum}

    @classmethod
    def from_arrays(cls, arrays: dict[str, np.ndarray], prefix: str, clip: bool) -> MinMaxScaling:
        return cls(
            minimum=np.asarray(arrays[f"{prefix}_min"], dtype=np.float64),
            maximum=np.asarray(arrays[f"{prefix}_max"], dtype=np.float64),
            clip=clip,
        )


@dataclass(frozen=True)
class SAEScaling:
    """One scaler per space: state [8], action [5], effect [5]."""

    state: MinMaxScaling
    action: MinMaxScaling
    effect: MinMaxScaling

    @classmethod
    def fit(
        cls, state: np.ndarray, action: np.ndarray, effect: np.ndarray, clip: bool = True
    ) -> SAEScaling:
        return cls(
            state=MinMaxScaling.fit(state, clip, "state"),
            action=MinMaxScaling.fit(action, clip, "action"),
            effect=MinMaxScaling.fit(effect, clip, "effect"),
        )

    def to_arrays(self) -> dict[str, np.ndarray]:
        return {
            **self.state.to_arrays("state"),
            **self.action.to_arrays("action"),
            **self.effect.to_arrays("effect"),
        }

    @classmethod
    def from_arrays(cls, arrays: dict[str, np.ndarray], clip: bool = True) -> SAEScaling:
        return cls(
            state=MinMaxScaling.from_arrays(arrays, "state", clip),
            action=MinMaxScaling.from_arrays(arrays, "action", clip),
            effect=MinMaxScaling.from_arrays(arrays, "effect", clip),
        )
