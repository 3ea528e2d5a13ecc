"""The 2D world's rules (Section 5.3) on hand-computed cases."""

from __future__ import annotations

import numpy as np
import pytest

from latentim.config.iac import AreaRect, PlaygroundConfig
from latentim.envs.playground2d import AREA_RANDOM, AREA_SLIPPERY, AREA_STICKY, Playground2D

WORLD = Playground2D()


def step(*rows: tuple[float, float, float, float, float], seed: int = 0) -> np.ndarray:
    return WORLD.step(np.array(rows, dtype=float), np.random.default_rng(seed))


def test_thesis_example_without_area_effect_is_scaled_by_a1() -> None:
    # 5.3: h = 0.5 at x = 1.2 moves to 1.7 before the area rule; A1 (x >= 1, y >= 1) triples it.
    np.testing.assert_allclose(step((0.5, 0.0, 0.9, 1.2, 4.0)), [[1.2 + 1.5, 4.0]])


@pytest.mark.parametrize(
    ("f", "expected"),
    [
        (0.0, [4.0 - 0.3, 4.0 - 1.2]),  # reversed: (-0.1, -0.4) * 3
        (0.3299, [4.0 - 0.3, 4.0 - 1.2]),
        (0.33, [4.0, 4.0]),  # cancelled
        (0.6599, [4.0, 4.0]),
        (0.66, [4.0 + 0.3, 4.0 + 1.2]),  # kept
        (0.999, [4.0 + 0.3, 4.0 + 1.2]),
    ],
)
def test_frequency_rule_reverses_cancels_keeps(f: float, expected: list[float]) -> None:
    np.testing.assert_allclose(step((0.1, 0.4, f, 4.0, 4.0))[0], expected)


def test_sticky_area_halves_the_command() -> None:
    # A2 = {x < 1}: (0.4, -0.6) kept, then / 2.
    np.testing.assert_allclose(step((0.4, -0.6, 0.8, 0.5, 5.0)), [[0.7, 4.7]])
    # reversed then halved
    np.testing.assert_allclose(step((0.4, -0.6, 0.1, 0.5, 5.0)), [[0.3, 5.3]])


def test_walls_clip_positions() -> None:
    np.testing.assert_allclose(step((0.9, 0.9, 0.9, 7.5, 7.9)), [[8.0, 8.0]])
    np.testing.assert_allclose(step((0.9, 0.9, 0.1, 1.5, 2.0)), [[0.0, 0.0]])


def test_area_layout_on_the_borders() -> None:
    x = np.array([0.0, 0.999, 1.0, 1.0, 8.0, 8.0, 0.5])
    y = np.array([0.0, 7.0, 0.999, 1.0, 0.5, 8.0, 8.0])
    expected = [
        AREA_STICKY,
        AREA_STICKY,
        AREA_RANDOM,
        AREA_SLIPPERY,
        AREA_RANDOM,
        AREA_SLIPPERY,
        AREA_STICKY,
    ]
    assert WORLD.area_of(x, y).tolist() == expected


def test_random_area_ignores_command_and_frequency() -> None:
    rng = np.random.default_rng(3)
    n = 4000
    sm = np.column_stack(
        [np.full(n, 0.9), np.full(n, 0.9), rng.random(n), np.full(n, 4.0), np.full(n, 0.5)]
    )
    out = WORLD.step(sm, np.random.default_rng(4))
    move = out - sm[:, 3:]
    # uniform in [-1, 1) on x; y clipped at the wall 0 from 0.5 - 1
    assert move[:, 0].min() >= -1.0 and move[:, 0].max() < 1.0
    assert abs(move[:, 0].mean()) < 0.05 and 0.3 < move[:, 0].std() < 0.65
    assert out[:, 1].min() == 0.0
    # independent of the frequency: same draws for any f
    sm2 = sm.copy()
    sm2[:, 2] = 0.5
    np.testing.assert_array_equal(WORLD.step(sm2, np.random.default_rng(4)), out)


def test_same_seed_same_outcome_and_batch_shape() -> None:
    sm = WORLD.sample_sm(500, np.random.default_rng(0))
    a = WORLD.step(sm, np.random.default_rng(1))
    b = WORLD.step(sm, np.random.default_rng(1))
    assert a.shape == (500, 2)
    np.testing.assert_array_equal(a, b)


def test_samples_lie_in_the_sm_space() -> None:
    sm = WORLD.sample_sm(10_000, np.random.default_rng(0))
    assert (sm[:, :2] > -1).all() and (sm[:, :2] < 1).all()
    assert (sm[:, 2] >= 0).all() and (sm[:, 2] < 1).all()
    assert (sm[:, 3:] >= 0).all() and (sm[:, 3:] < 8).all()


def test_layout_is_configurable() -> None:
    cfg = PlaygroundConfig(
        sticky_area=AreaRect(x_min=7.0, x_max=8.0, y_min=0.0, y_max=8.0),
        random_area=AreaRect(x_min=0.0, x_max=1.0, y_min=0.0, y_max=1.0),
        slippery_factor=2.0,
    )
    world = Playground2D(cfg)
    out = world.step(
        np.array([[0.5, 0.5, 0.9, 7.2, 3.0], [0.5, 0.5, 0.9, 0.5, 3.0]]), np.random.default_rng(0)
    )
    np.testing.assert_allclose(out, [[7.45, 3.25], [1.5, 4.0]])


def test_bad_shape_is_refused() -> None:
    with pytest.raises(ValueError, match=r"shape \[n, 5\]"):
        WORLD.step(np.zeros((3, 4)), np.random.default_rng(0))


def test_nan_input_is_refused() -> None:
    sm = np.zeros((3, 5))
    sm[1, 2] = np.nan
    with pytest.raises(ValueError, match=r"NaN/inf in rows \[1\]"):
        WORLD.step(sm, np.random.default_rng(0))
