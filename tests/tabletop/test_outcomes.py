"""What Section 8.1 implies about the outcomes, on samples of the thesis world; and the
pictures of `latentim show`."""

from __future__ import annotations

import subprocess
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from latentim.config.tabletop import TableTopConfig
from latentim.envs.tabletop import TableTopSimulator, sample_interaction
from latentim.envs.tabletop.names import FLAG_IK_FAILED

REPO = Path(__file__).resolve().parents[2]


def _lift_shares(carrier: str, n_per: int, seed: int = 11) -> dict[tuple[str, str], float]:
    cfg = TableTopConfig(carrier=carrier)
    sim = TableTopSimulator(cfg)
    lifted: dict[tuple[str, str], list[bool]] = defaultdict(list)
    for i in range(9 * n_per):
        spec = sample_interaction(cfg, seed, i)
        res = sim.run(spec)
        if res.flags == 0:
            lifted[(spec.object.name, spec.aperture)].append(
                bool(res.effect[2] > cfg.lift_threshold)
            )
    return {k: float(np.mean(v)) for k, v in lifted.items()}


@pytest.mark.slow
@pytest.mark.parametrize("carrier", ["floating", "arm"])
def test_closed_never_lifts_open_and_half_open_sometimes(carrier: str) -> None:
    shares = _lift_shares(carrier, n_per=40)
    for obj in ("cup", "cylinder", "sphere"):
        assert shares[(obj, "closed")] == 0.0
    # open lifts often, but the cup's handle sometimes pushes it out of the hand
    assert 0.2 < shares[("cup", "open")] < 0.95
    assert shares[("sphere", "open")] > 0.5 and shares[("cylinder", "open")] > 0.5
    # half-open lifts only what fits between the parallel fingers: never the 15 cm cup
    assert shares[("cup", "half_open")] == 0.0
    assert 0.05 < shares[("cylinder", "half_open")] < 0.95


@pytest.mark.slow
def test_arm_ik_succeeds_on_nearly_every_path() -> None:
    cfg = TableTopConfig(carrier="arm")
    sim = TableTopSimulator(cfg)
    failed = sum(
        bool(sim.run(sample_interaction(cfg, 2, i)).flags & FLAG_IK_FAILED) for i in range(180)
    )
    assert failed <= 2


def test_show_writes_before_and_after_png_and_gif(tmp_path: Path) -> None:
    png, gif = tmp_path / "cup.png", tmp_path / "cup.gif"
    r = subprocess.run(
        [
            sys.executable,
            "-c",
            "from latentim.cli import main; main()",
            "show",
            "--out",
            str(png),
            "--gif",
            str(gif),
            "--set",
            "tabletop.carrier=floating",
            "--object",
            "cup",
            "--aperture",
            "open",
            "--r-path",
            "0.28",
            "--phi-path",
            "0.6",
            "--yaw",
            "0.6",
        ],
        capture_output=True,
        text=True,
        cwd=REPO,
    )
    assert r.returncode == 0, r.stderr
    assert "cup open" in r.stdout
    img = np.asarray(Image.open(png))
    assert img.shape[:2] in ((240, 640), (240, 480))  # RGB 320x240 or depth 240x240 panels
    left, right = np.split(img[..., :3].astype(int), 2, axis=1)
    assert np.abs(left - right).mean() > 1.0  # before and after differ: the cup moved
    with Image.open(gif) as g:
        assert g.n_frames > 10
