"""The VAE variants inside the fit: torch_default gives the bytes of the code before, and the
manifest records the latent usage of the VAE it wrote."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import torch

from latentim.config import load_config_dict
from latentim.fit import fit_all
from latentim.representation.vae import LatentVAE
from representation.reference_bytes import digest, needs_reference_torch
from representation.synthetic import make_interactions, small_config_dict

# Computed with the code before the variants existed (commit 3c002a1, torch 2.13.0+cpu,
# x86-64), and retaken under latentim.numerics's pinned kernels (the earlier machine's
# bytes were not this AMD EPYC's): the same calls must still give these bytes.
REF_LABELS = "7c39111d9bd5deeef346db68b48d677f28ef1f1285f8db32b826708f66b5e0ab"
REF_LATENT = "8f3252bb5752ea8944db0e8f33a18247ab490ee849b7658495b4fc13a2b3a8f5"
REF_VAE_WEIGHTS = "e4db9b18c21c2b84debb06910bf72392b733ce15b32e1c479dbec7969452cbd7"


@needs_reference_torch
def test_torch_default_fit_gives_the_labels_of_the_code_before(
    one_thread: None, tmp_path: Path
) -> None:
    cfg = small_config_dict()
    cfg["representation"]["vae"]["variant"] = "torch_default"
    cfg["representation"]["regions"]["n_init"] = 1  # the GMM default before
    out = fit_all(
        load_config_dict(cfg),
        make_interactions(n=240, n_invalid=12, seed=0),
        tmp_path / "m",
        progress=False,
        figures=False,
    )
    z = np.load(out / "exploration_inputs.npz")
    keys = sorted(k for k in z.files if k.startswith("labels_"))
    assert len(keys) == 10
    assert digest([z[k] for k in keys]) == REF_LABELS
    assert digest([z["latent"]]) == REF_LATENT
    weights = torch.load(out / "vae.pt", weights_only=True)["weights"]
    assert digest([v.numpy() for v in weights.values()]) == REF_VAE_WEIGHTS


def test_the_fit_records_the_latent_usage(tmp_path: Path) -> None:
    data = make_interactions(n=240, seed=1)
    cfg = small_config_dict()
    cfg["representation"]["regions"]["methods"] = ["latent", "random"]
    cfg["representation"]["regions"]["elbow_methods"] = []
    out = fit_all(load_config_dict(cfg), data, tmp_path / "m", progress=False, figures=False)
    usage = json.loads((out / "manifest.json").read_text())["vae"]["latent_usage"]
    vae = LatentVAE.from_state(torch.load(out / "vae.pt", weights_only=True))
    z = np.load(out / "exploration_inputs.npz")
    sae = np.concatenate([z["state"], z["action"], z["effect"]], axis=1)
    expected = vae.latent_usage(sae)
    assert usage["kl_per_dim_nats"] == list(expected.kl_per_dim)
    assert usage["n_active"] == expected.n_active == sum(k > 0.01 for k in expected.kl_per_dim)
    assert vae.variant == "keras"
