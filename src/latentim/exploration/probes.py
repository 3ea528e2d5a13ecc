"""Probe metrics (Sections 8.2, 8.4.3): a region's FM predicts every point of its region.

Returned per model: MSE in the scaled space (mean over the 5 channels) and the mean
absolute error of dx, dy, dz in cm and of dphi_z in degrees, dphi_z recovered by atan2
from the predicted sine and cosine and compared as a wrapped angle difference.
"""

from __future__ import annotations

import math

import torch


def probe_sums(
    pred: torch.Tensor, y: torch.Tensor, effect_min: torch.Tensor, effect_span: torch.Tensor
) -> torch.Tensor:
    """Per-model sums over points, [..., 5]: squared error (summed over channels), |dx|,
    |dy|, |dz| in cm, |dphi| in degrees. ``pred``: [..., n, 5]; ``y``: [n, 5] (scaled).

    Divide by the point count (and the squared error also by 5) to get the metrics.
    Float32 sums are exact enough over one chunk of points; callers add chunks in float64.
    """
    sq = (pred - y).square().sum(dim=(-1, -2))
    phys_pred = effect_min + pred * effect_span
    phys_true = effect_min + y * effect_span
    abs_cm = (phys_pred[..., :3] - phys_true[..., :3]).abs().sum(dim=-2) * 100.0
    phi_pred = torch.atan2(phys_pred[..., 3], phys_pred[..., 4])
    phi_true = torch.atan2(phys_true[..., 3], phys_true[..., 4])
    diff = torch.remainder(phi_pred - phi_true + math.pi, 2 * math.pi) - math.pi
    abs_deg = diff.abs().sum(dim=-1) * (180.0 / math.pi)
    return torch.cat([sq[..., None], abs_cm, abs_deg[..., None]], dim=-1)


def sums_to_metrics(sums: torch.Tensor, n_points: int) -> torch.Tensor:
    """[..., 5] sums -> (mse, mae_dx_cm, mae_dy_cm, mae_dz_cm, mae_dphi_deg)."""
    out = sums / n_points
    out[..., 0] = out[..., 0] / 5.0
    return out
