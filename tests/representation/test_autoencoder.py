"""The depth autoencoder (Section 6.1): shapes, round trip on a few images, save/load."""

from __future__ import annotations

import numpy as np
import pytest

from latentim.errors import DataError
from latentim.representation.autoencoder import ConvAutoencoderNet, DepthAutoencoder

from .synthetic import make_interactions


def test_thesis_sizes_128_to_8_to_128() -> None:
    ae = DepthAutoencoder.create(128, 8, [8, 16, 32, 32], seed=0, strides=[4, 2, 2, 2])
    imgs = np.full((2, 128, 128), 1.0, np.float32)
    ae.fit_depth_range(np.array([0.8, 1.2]))
    assert ae.encode(imgs).shape == (2, 8)
    assert ae.reconstruct(imgs).shape == (2, 128, 128)


def test_round_trip_on_a_few_images() -> None:
    data = make_interactions(n=6, side=32)  # two copies of each of three disc sizes
    imgs = data.depth[:3]
    ae = DepthAutoencoder.create(32, 8, [4, 8], seed=0)
    ae.fit_depth_range(imgs)
    # the fit's measure: per-image MSE in scaled units, the RMSE in metres from it
    before = ae.encode_with_error(imgs)[1].mean()
    losses = ae.fit(imgs, epochs=600, batch_size=3, learning_rate=3e-3, seed=0)
    after = ae.encode_with_error(imgs)[1].mean()
    rmse_m = np.sqrt(after) * (ae.depth_max - ae.depth_min)
    assert losses[-1] < 0.1 * losses[0]
    assert after < 0.05 * before
    assert rmse_m < 0.01  # the discs are 6-15 cm high: under 1 cm of error
    rec = ae.reconstruct(imgs)
    # each reconstruction is closest to its own original
    dist = ((rec[:, None] - imgs[None]) ** 2).sum(axis=(2, 3))
    np.testing.assert_array_equal(dist.argmin(axis=1), [0, 1, 2])
    codes, per_image = ae.encode_with_error(imgs)
    np.testing.assert_array_equal(codes, ae.encode(imgs))
    # encode_with_error compares with the float16-rounded input: equal to within 1 %
    assert per_image.mean() == pytest.approx(after, rel=1e-2)


def test_state_round_trip_gives_identical_codes() -> None:
    imgs = make_interactions(n=4, side=32).depth
    ae = DepthAutoencoder.create(32, 8, [4, 8], seed=0)
    ae.fit_depth_range(imgs)
    ae.fit(imgs, epochs=1, batch_size=2, learning_rate=1e-3, seed=0)
    np.testing.assert_array_equal(
        DepthAutoencoder.from_state(ae.state()).encode(imgs), ae.encode(imgs)
    )


def test_bad_shapes() -> None:
    with pytest.raises(DataError, match="not divisible"):
        ConvAutoencoderNet(100, 8, [4, 8, 8], [4, 2, 2])
    with pytest.raises(DataError, match="one per channel"):
        ConvAutoencoderNet(32, 8, [4, 8], [2])
    ae = DepthAutoencoder.create(32, 8, [4, 8], seed=0)
    with pytest.raises(DataError, match=r"shape \[N, 32, 32\], got \[2, 16, 16\]"):
        ae.encode(np.zeros((2, 16, 16), np.float32))
