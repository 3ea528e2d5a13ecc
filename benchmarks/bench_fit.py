"""Time ``fit_all`` (autoencoder, VAE, elbow, every region former) on a data set.

``python -m benchmarks fit`` fits the full data set (data/tabletop.zarr) with the thesis
config into a temporary folder and prints the time of every stage beside its target.
Options: ``--data=PATH``, ``--config=NAME_OR_PATH``, ``--allow-partial``, ``--threads=N``,
``--out=MODELS`` (keep the fitted models there instead of a temporary folder);
``--ae-speed`` only measures the autoencoder's training throughput for a few layer choices;
``--ae-compare`` trains the autoencoder variants (MSE / BCE loss, batch norm) on the first
``--images=N`` (default 8192) images of ``--data`` for ``--epochs=E`` (default 4) epochs and
prints the held-out reconstruction error on the object (pixels above the table).
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import torch

TARGET_TOTAL_S = 20 * 60  # issue 4: keep the full fit under ~20 minutes on this machine


def _option(argv: list[str], name: str, default: str) -> str:
    for a in argv:
        if a.startswith(f"--{name}="):
            return a.split("=", 1)[1]
    return default


def ae_speed(threads: int) -> None:
    """Training images per second of the conv autoencoder, for a few layer choices."""
    import numpy as np

    from latentim.representation.autoencoder import DepthAutoencoder

    torch.set_num_threads(threads)
    images = np.random.default_rng(0).uniform(0.6, 0.85, (768, 128, 128)).astype(np.float16)
    print(
        f"{'channels':<18}{'strides':<14}{'batch norm':<12}{'train img/s':>12}{'encode img/s':>14}"
    )
    for channels, strides, bn in (
        ([8, 16, 32, 32], [4, 2, 2, 2], True),
        ([8, 16, 32, 32], [4, 2, 2, 2], False),
        ([8, 16, 32, 32], [2, 2, 2, 2], False),
        ([16, 32, 64, 64], [4, 2, 2, 2], False),
    ):
        ae = DepthAutoencoder.create(128, 8, channels, 0, strides, bn)
        ae.fit_depth_range(images)
        ae.fit(images[:128], epochs=1, batch_size=128, learning_rate=1e-3, seed=0)  # warm-up
        t0 = time.perf_counter()
        ae.fit(images, epochs=1, batch_size=128, learning_rate=1e-3, seed=0)
        train = len(images) / (time.perf_counter() - t0)
        t0 = time.perf_counter()
        ae.encode_with_error(images)
        encode = len(images) / (time.perf_counter() - t0)
        print(f"{channels!s:<18}{strides!s:<14}{bn!s:<12}{train:>12.0f}{encode:>14.0f}")
    print("(a shared machine: other jobs compete for the cores)")


def ae_compare(data_path: str, n_images: int, epochs: int, allow_partial: bool) -> None:
    """Held-out foreground RMSE of the autoencoder variants after each epoch."""
    import numpy as np

    from latentim.fit import read_interactions
    from latentim.representation.autoencoder import DepthAutoencoder

    data = read_interactions(data_path, allow_partial=allow_partial)
    n = min(n_images, len(data))
    images = np.asarray(data.depth[:n]).astype(np.float16)
    n_test = max(1, n // 16)
    train, test = images[:-n_test], images[-n_test:].astype(np.float32)
    table = float(np.median(test[:, 0, 0]))
    foreground = test < table - 0.005
    print(
        f"{len(train)} training / {n_test} held-out images of {data_path}, table at {table:.3f} m"
    )
    print(
        f"{'loss':<6}{'batch norm':<12}" + "".join(f"{f'epoch {e + 1}':>10}" for e in range(epochs))
    )
    for loss, bn in (("mse", False), ("bce", False), ("bce", True)):
        ae = DepthAutoencoder.create(128, 8, [8, 16, 32, 32], 0, [4, 2, 2, 2], bn)
        ae.fit_depth_range(train)
        cells = []
        for e in range(epochs):
            ae.fit(train, epochs=1, batch_size=128, learning_rate=1e-3, seed=e, loss_name=loss)
            err = ae.reconstruct(test) - test
            cells.append(f"{100 * np.sqrt(np.mean(err[foreground] ** 2)):>8.2f}cm")
        print(f"{loss:<6}{bn!s:<12}" + "".join(cells), flush=True)
    print("held-out RMSE over the object's pixels (depth above the table), in cm")


def main(argv: list[str]) -> None:
    from latentim.stages import load_config

    if "--ae-compare" in argv:
        ae_compare(
            _option(argv, "data", "data/tabletop.zarr"),
            int(_option(argv, "images", "8192")),
            int(_option(argv, "epochs", "4")),
            "--allow-partial" in argv,
        )
        return
    if "--ae-speed" in argv:
        ae_speed(int(_option(argv, "threads", "1")))
        return
    from latentim.fit import fit_all, read_interactions, read_manifest

    data_path = _option(argv, "data", "data/tabletop.zarr")
    config = _option(argv, "config", "thesis")
    threads = int(_option(argv, "threads", "1"))
    torch.set_num_threads(threads)
    cfg = load_config(config)
    data = read_interactions(data_path, allow_partial="--allow-partial" in argv)
    print(f"data {data_path}: {len(data)} interactions, config {config}, torch threads {threads}")
    print("(timings on a shared machine are pessimistic: other jobs compete for the cores)")
    keep = _option(argv, "out", "")
    with tempfile.TemporaryDirectory() as tmp:
        target = Path(keep) if keep else Path(tmp) / "models"
        t0 = time.perf_counter()
        out = fit_all(cfg, data, target, progress=False, data_path=data_path)
        total = time.perf_counter() - t0
        manifest = read_manifest(out)
    print(f"{'stage':<22}{'seconds':>10}")
    for stage, seconds in manifest["timings_s"].items():
        print(f"{stage:<22}{seconds:>10.1f}")
    print(f"{'total':<22}{total:>10.1f}   target < {TARGET_TOTAL_S} s (full data set)")
    ae = manifest["autoencoder"]
    print(
        f"autoencoder: {ae['train_images']} images x {ae['epochs']} epochs,"
        f" reconstruction RMSE {100 * ae['recon_rmse_m_all']:.2f} cm"
    )
    print(f"elbow found: {manifest['elbow']['found']}")
