"""Time ``fit_all`` (autoencoder, VAE, elbow, every region former) on a data set.

``python -m benchmarks fit`` fits the full data set (data/tabletop.zarr) with the thesis
config into a temporary folder and prints the time of every stage beside its target.
Options: ``--data=PATH``, ``--config=NAME_OR_PATH``, ``--allow-partial``, ``--threads=N``,
``--out=MODELS`` (keep the fitted models there instead of a temporary folder),
``--jobs=J`` (the fit's ``-j``: its independent fits on J processes; ``--jobs=1,2`` fits
twice and prints the speed-up), ``--reuse-encoder=MODELS`` (take the autoencoder from a
models folder of the same data: times the rest of the fit, the part the jobs share;
with ``--valid-only`` for one that ``latentim reproduce`` fitted, which reads only the
valid interactions);
``--ae-speed`` only measures the autoencoder's training throughput for a few layer choices
(on ``--images=N`` synthetic images, default 768);
``--ae-compare`` trains the autoencoder variants (MSE / BCE loss, batch norm) on the first
``--images=N`` (default 8192) images of ``--data`` for ``--epochs=E`` (default 4) epochs and
prints the held-out reconstruction error on the object (pixels above the table).

The autoencoder is held to a floor measured in the same run (``benchmarks/floors.py``):
its conv, transposed-conv and linear layers' shapes at the training batch, forward and
backward, run back to back in torch on the same threads. The fit prints the stage's
FLOPs (epochs x training images x training FLOPs per image, plus one forward pass of every
valid image to encode it), the measured rate, the floor time and time / floor;
``--ae-speed`` prints each variant's training rate beside its floor.
``--floor-seconds=S`` (default 2) is about how long each floor is measured.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path
from typing import Any

import torch

TARGET_TOTAL_S = 20 * 60  # issue 4: keep the full fit under ~20 minutes on this machine


def _option(argv: list[str], name: str, default: str) -> str:
    for a in argv:
        if a.startswith(f"--{name}="):
            return a.split("=", 1)[1]
    return default


def ae_speed(threads: int, n_images: int = 768, floor_seconds: float = 2.0) -> None:
    """Training images per second of the conv autoencoder, for a few layer choices, beside
    the floor: the same layers' shapes at the same batch in torch, measured now."""
    import numpy as np

    from benchmarks.floors import conv_rate
    from latentim.representation.autoencoder import DepthAutoencoder

    torch.set_num_threads(threads)
    images = np.random.default_rng(0).uniform(0.6, 0.85, (n_images, 128, 128)).astype(np.float16)
    print(
        f"{'channels':<18}{'strides':<14}{'batch norm':<12}{'train img/s':>12}{'encode img/s':>14}"
        f"{'MFLOP/img':>11}{'floor GFLOP/s':>15}{'floor img/s':>13}{'of floor':>10}"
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
        cost, rate = conv_rate(ae.net, 128, 128, threads, seconds=floor_seconds)
        floor = rate * 1e9 / cost.train
        print(
            f"{channels!s:<18}{strides!s:<14}{bn!s:<12}{train:>12.0f}{encode:>14.0f}"
            f"{cost.train / 1e6:>11.1f}{rate:>15.1f}{floor:>13.0f}{train / floor:>10.0%}"
        )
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
    floor_seconds = float(_option(argv, "floor-seconds", "2"))
    if "--ae-speed" in argv:
        ae_speed(
            int(_option(argv, "threads", "1")), int(_option(argv, "images", "768")), floor_seconds
        )
        return
    from latentim.fit import fit_all, read_interactions, read_manifest

    data_path = _option(argv, "data", "data/tabletop.zarr")
    config = _option(argv, "config", "thesis")
    threads = int(_option(argv, "threads", "1"))
    torch.set_num_threads(threads)
    cfg = load_config(config)
    if "--valid-only" in argv:  # the pipeline's reading (a models folder of `reproduce`)
        from latentim.data.store import open_interactions

        data = open_interactions(Path(data_path), only_valid=True)
    else:
        data = read_interactions(data_path, allow_partial="--allow-partial" in argv)
    print(f"data {data_path}: {len(data)} interactions, config {config}, torch threads {threads}")
    print("(timings on a shared machine are pessimistic: other jobs compete for the cores)")
    keep = _option(argv, "out", "")
    reuse = _option(argv, "reuse-encoder", "") or None
    job_counts = [int(j) for j in _option(argv, "jobs", "1").split(",")]
    totals: dict[int, float] = {}
    for jobs in job_counts:
        with tempfile.TemporaryDirectory() as tmp:
            target = Path(keep) / f"j{jobs}" if keep else Path(tmp) / "models"
            t0 = time.perf_counter()
            out = fit_all(
                cfg, data, target, progress=False, data_path=data_path, reuse_encoder=reuse,
                n_jobs=jobs,
            )  # fmt: skip
            totals[jobs] = time.perf_counter() - t0
            manifest = read_manifest(out)
        print(f"-j {jobs}" + (f", autoencoder reused from {reuse}" if reuse else ""))
        print(f"{'stage':<22}{'seconds':>10}")
        for stage, seconds in manifest["timings_s"].items():
            print(f"{stage:<22}{seconds:>10.1f}")
        total = totals[jobs]
        print(f"{'total':<22}{total:>10.1f}   target < {TARGET_TOTAL_S} s (full data set)")
    if len(totals) > 1:
        base = totals[job_counts[0]]
        for jobs, t in totals.items():
            print(f"speed-up of -j {jobs} over -j {job_counts[0]}: {base / t:.2f}x")
    if reuse:
        return
    ae = manifest["autoencoder"]
    print(
        f"autoencoder: {ae['train_images']} images x {ae['epochs']} epochs,"
        f" reconstruction RMSE {100 * ae['recon_rmse_m_all']:.2f} cm"
    )
    print(f"elbow found: {manifest['elbow']['found']}")
    autoencoder_floor(cfg, manifest, int(data.depth.shape[1]), threads, floor_seconds)


def autoencoder_floor(
    cfg: Any, manifest: dict[str, Any], image_size: int, threads: int, floor_seconds: float
) -> tuple[float, float]:
    """Print and return (floor seconds, stage seconds / floor) of the fit's autoencoder
    stage: its FLOPs against the same layers' shapes measured now in torch."""
    from benchmarks.floors import conv_rate
    from latentim.representation.autoencoder import DepthAutoencoder

    acfg = cfg.representation.autoencoder
    net = DepthAutoencoder.create(
        image_size, acfg.latent_dim, acfg.channels, 0, acfg.strides, acfg.batch_norm
    ).net
    cost, rate = conv_rate(net, image_size, acfg.batch_size, threads, seconds=floor_seconds)
    ae = manifest["autoencoder"]
    per_epoch = ae["train_images"] * cost.train
    flops = ae["epochs"] * per_epoch + manifest["n_valid"] * cost.forward
    floor = flops / (rate * 1e9)
    stage = manifest["timings_s"]["autoencoder"]
    print(
        f"autoencoder floor: {per_epoch:.3g} FLOPs per epoch ({cost.train / 1e6:.1f} M per "
        f"image), {flops:.3g} for the stage (train + encode); the same conv shapes in torch, "
        f"measured now on {threads} thread(s): {rate:.1f} GFLOP/s"
    )
    print(
        f"  stage {stage:.1f} s, floor {floor:.1f} s: time / floor {stage / floor:.2f}x "
        f"({floor / stage:.0%} of the floor's speed)"
    )
    return floor, stage / floor
