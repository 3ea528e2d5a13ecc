"""The two VAE variants (Section 6.3): the Keras example's by hand, torch_default unchanged."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from latentim.config import load_config_dict
from latentim.representation.vae import (
    KERAS_EPSILON,
    KerasAdam,
    LatentVAE,
    VAENet,
    gaussian_kl,
    glorot_uniform_,
    keras_bce,
    keras_vae_loss,
)
from representation.reference_bytes import digest, needs_reference_torch


def structured(n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    t = rng.uniform(size=(n, 2))
    w = rng.uniform(-1, 1, size=(2, 18))
    return (1 / (1 + np.exp(-(t @ w) * 3))).astype(np.float32)


# Computed with the code before the variants existed (commit 3c002a1, torch 2.13.0+cpu,
# x86-64), and retaken under latentim.numerics's pinned kernels (the earlier machine's
# bytes were not this AMD EPYC's): the same calls must still give these bytes.
REF_VAE = "6a15cc3ba56e78e4491039f5df4ad8158653b9a5ca77a1fa71e14de2ceb8825b"


@needs_reference_torch
def test_torch_default_vae_gives_the_weights_of_the_code_before(one_thread: None) -> None:
    x = structured(300)
    vae = LatentVAE.create(18, 9, 3, seed=0, variant="torch_default")
    vae.fit(x, epochs=5, batch_size=100, learning_rate=1e-3, seed=0)
    weights = [v.numpy() for v in vae.net.state_dict().values()]
    assert digest([*weights, vae.encode(x)]) == REF_VAE


def test_keras_initialisation_is_glorot_uniform_with_zero_biases() -> None:
    vae = LatentVAE.create(4, 3, 2, seed=5, variant="keras")
    gen = torch.Generator().manual_seed(5)
    net = vae.net
    # the five dense layers in the order the Keras example builds them
    keras_order = [net.hidden[0], net.mu, getattr(net, net.head_name), *net.decoder[::2]]
    for layer in keras_order:
        fan_out, fan_in = layer.weight.shape
        bound = math.sqrt(6 / (fan_in + fan_out))
        expected = torch.empty(fan_out, fan_in).uniform_(-bound, bound, generator=gen)
        torch.testing.assert_close(layer.weight.data, expected, rtol=0, atol=0)
        assert layer.weight.abs().max() <= bound
        assert torch.count_nonzero(layer.bias) == 0
    # the module order is the Keras build order: glorot_uniform_ walks the same layers
    assert [m for m in vae.net.modules() if isinstance(m, torch.nn.Linear)] == keras_order


def test_glorot_uniform_has_the_glorot_variance() -> None:
    layer = torch.nn.Linear(300, 200)
    glorot_uniform_(layer, torch.Generator().manual_seed(0))
    bound = math.sqrt(6 / 500)
    w = layer.weight.detach().numpy()
    assert w.max() <= bound and w.min() >= -bound and w.max() > 0.99 * bound
    assert w.var() == pytest.approx(bound**2 / 3, rel=0.02)  # Var U(-b, b) = b^2 / 3 = 2 / 500


def test_keras_create_leaves_the_global_generator_alone() -> None:
    torch.manual_seed(123)
    before = torch.get_rng_state()
    LatentVAE.create(18, 9, 3, seed=0, variant="keras")
    assert torch.equal(torch.get_rng_state(), before)


def test_log_variance_head_and_reparameterisation_by_hand() -> None:
    net = VAENet(2, 2, 1, variant="keras")
    with torch.no_grad():
        net.hidden[0].weight.copy_(torch.tensor([[1.0, -1.0], [0.5, 2.0]]))
        net.hidden[0].bias.copy_(torch.tensor([0.0, -1.0]))
        net.mu.weight.copy_(torch.tensor([[2.0, 1.0]]))
        net.mu.bias.copy_(torch.tensor([0.5]))
        net.log_var.weight.copy_(torch.tensor([[-1.0, 0.5]]))
        net.log_var.bias.copy_(torch.tensor([0.25]))
        net.decoder[0].weight.copy_(torch.tensor([[1.0], [-2.0]]))
        net.decoder[0].bias.copy_(torch.tensor([0.0, 1.0]))
        net.decoder[2].weight.copy_(torch.tensor([[1.0, 1.0], [0.0, -1.0]]))
        net.decoder[2].bias.copy_(torch.tensor([0.1, 0.2]))
    x = torch.tensor([[0.8, 0.2]])
    eps = torch.tensor([[0.7]])
    # by hand: h = relu([0.6, -0.2]) = [0.6, 0]; mu = 1.7; log_var = -0.35
    mu, log_var = 1.7, -0.35
    z = mu + math.exp(0.5 * log_var) * 0.7
    d = [max(0.0, z), max(0.0, -2 * z + 1)]
    logits_hand = [d[0] + d[1] + 0.1, -d[1] + 0.2]
    with torch.no_grad():
        logits, mu_t, head = net(x, eps)
    assert float(mu_t) == pytest.approx(mu) and float(head) == pytest.approx(log_var)
    np.testing.assert_allclose(logits.detach().numpy()[0], logits_hand, rtol=1e-6)
    with torch.no_grad():
        _, log_sigma = net.encode(x)
        _, posterior_log_var = net.posterior(x)
    assert float(log_sigma) == pytest.approx(log_var / 2)
    assert float(posterior_log_var) == pytest.approx(log_var)


def test_keras_loss_and_kl_by_hand() -> None:
    # logits 0 -> p = 0.5: Keras BCE = ln 2 per feature, times original_dim = 18
    zero = torch.zeros(2, 3)
    got = keras_vae_loss(torch.zeros(2, 18), torch.full((2, 18), 0.3), zero, zero)
    assert float(got) == pytest.approx(18 * math.log(2), rel=1e-6)
    # KL per dim of N(1, 4) to N(0, 1) = (mu^2 + sigma^2 - 1 - ln sigma^2) / 2
    mu, log_var = torch.full((1, 3), 1.0), torch.full((1, 3), math.log(4.0))
    kl = (1 + 4 - 1 - math.log(4)) / 2
    torch.testing.assert_close(gaussian_kl(mu, log_var), torch.full((1, 3), kl))
    got = keras_vae_loss(torch.zeros(1, 18), torch.full((1, 18), 0.5), mu, log_var)
    assert float(got) == pytest.approx(18 * math.log(2) + 3 * kl, rel=1e-6)


def test_keras_bce_clips_the_probability_like_keras() -> None:
    logits = torch.tensor([[30.0, -30.0, 2.0]], requires_grad=True)
    target = torch.tensor([[0.0, 1.0, 1.0]])
    loss = keras_bce(logits, target)
    p_hi = np.float32(1) - np.float32(KERAS_EPSILON)  # float32 1 - 1e-7
    expected = [-math.log(1 - float(p_hi)), -math.log(KERAS_EPSILON), math.log1p(math.exp(-2))]
    np.testing.assert_allclose(loss.detach().numpy()[0], expected, rtol=1e-4)
    loss.sum().backward()
    assert logits.grad is not None
    assert logits.grad[0, 0] == 0 and logits.grad[0, 1] == 0  # clipped: no gradient
    assert float(logits.grad[0, 2]) == pytest.approx(1 / (1 + math.exp(-2)) - 1, rel=1e-5)


def test_keras_adam_is_the_keras_update_by_hand() -> None:
    p = torch.nn.Parameter(torch.tensor([1.0, -2.0]))
    opt = KerasAdam([p], lr=0.1)
    grads = [torch.tensor([0.5, 1e-9]), torch.tensor([-0.25, 2.0])]
    m = np.zeros(2)
    v = np.zeros(2)
    ref = np.array([1.0, -2.0])
    for t, g in enumerate(grads, start=1):
        p.grad = g.clone()
        opt.step()
        gn = g.double().numpy()
        m = 0.9 * m + 0.1 * gn
        v = 0.999 * v + 0.001 * gn**2
        lr_t = 0.1 * math.sqrt(1 - 0.999**t) / (1 - 0.9**t)
        ref = ref - lr_t * m / (np.sqrt(v) + 1e-7)
        np.testing.assert_allclose(p.detach().numpy(), ref, rtol=1e-6)
    # torch's Adam puts epsilon after the bias correction: a tiny gradient moves it further
    q = torch.nn.Parameter(torch.tensor([0.0]))
    torch_opt = torch.optim.Adam([q], lr=0.1, eps=1e-7)
    q.grad = torch.tensor([1e-9])
    torch_opt.step()
    k = torch.nn.Parameter(torch.tensor([0.0]))
    keras_opt = KerasAdam([k], lr=0.1)
    k.grad = torch.tensor([1e-9])
    keras_opt.step()
    assert abs(k.item()) < abs(q.item())


def test_latent_usage_by_hand() -> None:
    for variant in ("keras", "torch_default"):
        vae = LatentVAE.create(4, 3, 3, seed=0, variant=variant)
        net = vae.net
        head = net.log_var if variant == "keras" else net.log_sigma
        log_var = torch.tensor([math.log(4.0), 0.0, -2.0])
        with torch.no_grad():
            for layer in (net.mu, head):
                layer.weight.zero_()
            net.mu.bias.copy_(torch.tensor([1.0, 0.0, 0.05]))
            head.bias.copy_(log_var if variant == "keras" else log_var / 2)
        usage = vae.latent_usage(np.full((5, 4), 0.5, np.float32))
        kl = [(1 + 4 - 1 - math.log(4)) / 2, 0.0, (0.05**2 + math.exp(-2) - 1 + 2) / 2]
        np.testing.assert_allclose(usage.kl_per_dim, kl, rtol=1e-6, atol=1e-12)
        assert usage.active == (True, False, True) and usage.n_active == 2
        assert vae.latent_usage(np.full((5, 4), 0.5, np.float32), 1.0).n_active == 1


def test_keras_variant_trains_is_seeded_and_round_trips() -> None:
    x = structured(600)
    vae = LatentVAE.create(18, 9, 3, seed=0, variant="keras")
    losses = vae.fit(x, epochs=40, batch_size=100, learning_rate=1e-2, seed=0)
    assert np.mean(losses[-5:]) < 0.9 * losses[0]
    again = LatentVAE.create(18, 9, 3, seed=0, variant="keras")
    again.fit(x, epochs=40, batch_size=100, learning_rate=1e-2, seed=0)
    np.testing.assert_array_equal(again.encode(x), vae.encode(x))
    loaded = LatentVAE.from_state(vae.state())
    assert loaded.variant == "keras"
    np.testing.assert_array_equal(loaded.encode(x), vae.encode(x))
    torch_vae = LatentVAE.create(18, 9, 3, seed=0, variant="torch_default")
    torch_vae.fit(x, epochs=40, batch_size=100, learning_rate=1e-2, seed=0)
    assert not np.allclose(torch_vae.encode(x), vae.encode(x))


def test_a_vae_file_without_variant_loads_as_torch_default() -> None:
    vae = LatentVAE.create(18, 9, 3, seed=0, variant="torch_default")
    state = vae.state()
    del state["variant"]  # files written before the variants existed
    loaded = LatentVAE.from_state(state)
    assert loaded.variant == "torch_default"
    x = structured(20)
    np.testing.assert_array_equal(loaded.encode(x), vae.encode(x))


def test_the_thesis_config_uses_the_keras_variant() -> None:
    cfg = load_config_dict({})
    assert cfg.representation.vae.variant == "keras"
    assert cfg.representation.vae.seed_index == 0
    assert cfg.representation.regions.n_init == 10
