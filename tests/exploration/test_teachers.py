"""The teachers that are not the thesis's (EXP3, EXP3.S, ALP): hand-computed updates, a
two-region world in which each must come to prefer the learnable region, and the engine
against the reference loop with each of them choosing."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydantic import ValidationError

from latentim.config.exploration import ExplorationConfig
from latentim.config.teachers import TeachersConfig
from latentim.exploration.data_model import ExplorationData, RunSpec
from latentim.exploration.engine import LockstepEngine
from latentim.exploration.reference import run_reference
from latentim.exploration.selection import (
    BUILTIN_STRATEGIES,
    TEACHERS,
    make_strategy,
    select_region,
    strategy_names,
)
from latentim.exploration.streams import stream
from latentim.exploration.teachers import (
    AlpGreedy,
    AlpProportional,
    Exp3Params,
    Exp3Teacher,
    exp3s_policy,
    exp3s_update,
    rescaled_reward,
)
from latentim.exploration.teachers.alp import proportional_probabilities
from latentim.exploration.window_progress import learning_progress

NEW_TEACHERS = ("exp3", "exp3s", "alp_greedy", "alp_prop")


# ------------------------------------------------------------------ hand-computed cases


def test_exp3_weight_update_by_hand() -> None:
    # 3 arms, uniform policy, arm 1 earns 0.5, eta = 0.1: w_1 += 0.1 * 0.5 / (1/3) = 0.15
    w = exp3s_update(np.zeros(3), np.full(3, 1 / 3), arm=1, reward=0.5, eta=0.1, beta=0, alpha=0)
    np.testing.assert_allclose(w, [0.0, 0.15, 0.0], atol=1e-12)
    # its policy: e^0.15 / (2 + e^0.15) = 1.161834 / 3.161834 for arm 1
    np.testing.assert_allclose(exp3s_policy(w, 0.0), [0.316272, 0.367456, 0.316272], atol=1e-6)
    # EXP3.S mixes in epsilon / N: 0.9 * 0.367456 + 0.1 / 3
    assert exp3s_policy(w, 0.1)[1] == pytest.approx(0.9 * 0.367456 + 0.1 / 3, abs=1e-6)


def test_exp3s_weight_update_by_hand() -> None:
    # beta = 0.1, alpha = 0.5: gains (0.1, 0.6, 0.1) / (1/3) * 0.1 = v = (0.03, 0.18, 0.03)
    # w'_0 = log(0.5 e^0.03 + 0.25 (e^0.18 + e^0.03)), w'_1 = log(0.5 e^0.18 + 0.25 * 2 e^0.03)
    w = exp3s_update(
        np.zeros(3), np.full(3, 1 / 3), arm=1, reward=0.5, eta=0.1, beta=0.1, alpha=0.5
    )
    e03, e18 = math.exp(0.03), math.exp(0.18)
    w0 = math.log(0.5 * e03 + 0.25 * (e18 + e03))
    w1 = math.log(0.5 * e18 + 0.25 * (2 * e03))
    np.testing.assert_allclose(w, [w0, w1, w0], rtol=1e-12)
    assert w0 == pytest.approx(0.06966, abs=1e-5) and w1 == pytest.approx(0.10781, abs=1e-5)


def test_reward_rescaled_by_quantiles() -> None:
    history = np.arange(11.0)  # quantiles 0.2 -> 2, 0.8 -> 8
    assert rescaled_reward(1.0, history, 0.2, 0.8) == -1.0
    assert rescaled_reward(9.0, history, 0.2, 0.8) == 1.0
    assert rescaled_reward(5.0, history, 0.2, 0.8) == pytest.approx(0.0)
    assert rescaled_reward(3.5, history, 0.2, 0.8) == pytest.approx(2 * 1.5 / 6 - 1)
    assert rescaled_reward(4.0, np.array([4.0]), 0.2, 0.8) == 0.0  # coinciding quantiles


def test_exp3_reads_the_reward_of_its_last_arm_at_the_next_step() -> None:
    cfg = TeachersConfig(eta=0.5, reward_low_quantile=0.0, reward_high_quantile=1.0)
    teacher = Exp3Teacher(Exp3Params.exp3(cfg))
    arm = teacher.select(0, np.array([0.0, 0.0]), stream(1, "select", 0))
    assert teacher.state is not None and teacher.state.updates == 0
    lp = np.array([0.0, 0.0])
    lp[arm] = 2.0  # its first reward: the history [2] rescales it to 0, no change
    teacher.select(1, lp, stream(1, "select", 1))
    np.testing.assert_allclose(teacher.state.weights, 0.0)
    arm2, policy = teacher.state.arm, teacher.state.policy.copy()
    lp[arm2] = 3.0 if arm2 != arm else 4.0  # above every earlier reward: +1
    teacher.select(2, lp, stream(1, "select", 2))
    expected = np.zeros(2)
    expected[arm2] = 0.5 * 1.0 / policy[arm2]
    np.testing.assert_allclose(teacher.state.weights, expected)
    assert teacher.state.rewards == [2.0, lp[arm2]]


def test_exp3s_with_alpha_none_shares_weights_as_one_over_t() -> None:
    cfg = TeachersConfig(eta=1.0, epsilon=0.0, reward_low_quantile=0.0, reward_high_quantile=1.0)
    teacher = Exp3Teacher(Exp3Params.exp3s(cfg))
    teacher.select(0, np.zeros(2), stream(2, "select", 0))
    arm = teacher.state.arm
    lp = np.zeros(2)
    lp[arm] = 1.0
    teacher.select(1, lp, stream(2, "select", 1))
    # t = 1: alpha = 1, each weight is the other's v; the reward was rescaled to 0, so v = 0
    np.testing.assert_allclose(teacher.state.weights, [0.0, 0.0], atol=1e-12)


def test_alp_uses_the_absolute_progress() -> None:
    lp = np.array([0.1, -0.3, 0.2])
    assert AlpGreedy(0.0).select(0, lp, np.random.default_rng(0)) == 1  # |−0.3| is largest
    np.testing.assert_allclose(proportional_probabilities(np.abs(lp)), [1 / 6, 3 / 6, 2 / 6])
    picks = [AlpProportional(0.0).select(0, lp, np.random.default_rng(i)) for i in range(3000)]
    shares = np.bincount(picks, minlength=3) / 3000
    np.testing.assert_allclose(shares, [1 / 6, 1 / 2, 1 / 3], atol=0.03)


def test_alp_tries_undefined_regions_first_and_all_zero_is_uniform() -> None:
    lp = np.array([0.5, np.nan, np.nan])
    np.testing.assert_allclose(proportional_probabilities(np.abs(lp)), [0.0, 0.5, 0.5])
    assert AlpGreedy(0.0, "lowest").select(0, lp, np.random.default_rng(0)) == 1
    np.testing.assert_allclose(proportional_probabilities(np.zeros(4)), 0.25)


def test_alp_random_share_draws_uniformly() -> None:
    lp = np.array([0.0, 1.0])
    picks = [AlpGreedy(1.0).select(0, lp, np.random.default_rng(i)) for i in range(2000)]
    assert 0.45 < np.mean(picks) < 0.55


# ------------------------------------------------------------------ the two-region world


def two_region_world(name: str, steps: int, seed: int = 0) -> np.ndarray:
    """Region 0's error falls by 0.002 per record (LP = 16 * 0.002 = 0.032 once its
    history is full); region 1's is uniform noise on [0.5, 0.55] (|LP| about 0.005).
    Bootstrapping gives each 8 records, as the thesis's K / kappa. Returns the choices."""
    noise = np.random.default_rng(seed)
    history: list[list[float]] = [[], []]

    def record(region: int) -> None:
        n = len(history[region])
        history[region].append(10.0 - 0.002 * n if region == 0 else noise.uniform(0.5, 0.55))

    for _ in range(8):
        record(0)
        record(1)
    spec = RunSpec(0, "latent", name, 0.3, 2, seed=seed)
    strategy = make_strategy(name, spec)
    chosen = []
    for s in range(steps):
        lp = np.array([learning_progress(np.array(h), 16) for h in history])
        region = select_region(name, strategy, s, lp, stream(seed, "select", 8 + s))
        record(region)
        chosen.append(region)
    return np.array(chosen)


@pytest.mark.parametrize("name", ["ime", "alp_greedy", "alp_prop"])
def test_lp_teachers_prefer_the_learnable_region(name: str) -> None:
    chosen = two_region_world(name, steps=400)
    assert np.mean(chosen[200:] == 0) > 0.75, np.bincount(chosen[200:])


@pytest.mark.parametrize("name", ["exp3", "exp3s"])
def test_bandits_prefer_the_learnable_region(name: str) -> None:
    # at the paper's eta = 1e-3 a weight moves ~1e-3 per step: the preference needs
    # thousands of steps (at the thesis's 400 the policy stays near uniform, docs/teachers.md)
    chosen = two_region_world(name, steps=4000)
    late = np.mean(chosen[-1000:] == 0)
    early = np.mean(chosen[:400] == 0)
    assert late > 0.8 and late > early, (early, late)


# ------------------------------------------------------------------ registry and config


def test_teachers_are_registered_builtin_strategies() -> None:
    assert set(NEW_TEACHERS) <= set(strategy_names())
    assert set(NEW_TEACHERS) <= BUILTIN_STRATEGIES
    assert set(NEW_TEACHERS) == set(TEACHERS)


def test_every_run_gets_its_own_teacher(small_data: ExplorationData) -> None:
    cfg = ExplorationConfig(hidden_units=8, K=32, steps=2, probe_every=2)
    specs = [RunSpec(i, "latent", "exp3s", 0.3, 2, seed=i, K=32, steps=2) for i in range(3)]
    engine = LockstepEngine(small_data, specs, cfg)
    assert len({id(s) for s in engine.strategies}) == 3


def test_teacher_parameters_come_from_the_config() -> None:
    cfg = TeachersConfig(eta=0.25, epsilon=0.1, alp_random_share=0.4)
    spec = RunSpec(0, "latent", "exp3s", 0.3, 2, seed=0)
    exp3s = make_strategy("exp3s", spec, teachers=cfg)
    assert isinstance(exp3s, Exp3Teacher)
    assert (exp3s.params.eta, exp3s.params.epsilon) == (0.25, 0.1)
    exp3 = make_strategy("exp3", spec, teachers=cfg)
    assert isinstance(exp3, Exp3Teacher)
    assert (exp3.params.epsilon, exp3.params.beta, exp3.params.alpha) == (0.0, 0.0, 0.0)
    greedy = make_strategy("alp_greedy", spec, "lowest", cfg)
    assert greedy == AlpGreedy(0.4, "lowest")


@pytest.mark.parametrize(
    ("values", "field"),
    [
        ({"eta": 0.0}, "eta"),
        ({"epsilon": 1.5}, "epsilon"),
        ({"alp_random_share": -0.1}, "alp_random_share"),
        ({"reward_low_quantile": 0.9}, "reward_low_quantile"),
    ],
)
def test_bad_teacher_parameters_name_field_and_value(values: dict, field: str) -> None:
    with pytest.raises(ValidationError) as err:
        ExplorationConfig.model_validate({"teachers": values})
    text = str(err.value)
    assert field in text and str(next(iter(values.values()))) in text


# ------------------------------------------------------------------ engine vs reference


@pytest.mark.parametrize("kernel_name", ["torch", "native"])
def test_engine_equals_reference_with_teachers_choosing(
    small_data: ExplorationData, small_config: ExplorationConfig, kernel_name: str,
    request: pytest.FixtureRequest,
) -> None:  # fmt: skip
    if kernel_name == "native":
        request.getfixturevalue("kernel")  # skipped where it cannot be built
    cfg = small_config.model_copy(update={"engine_kernel": kernel_name, "steps": 16})
    specs = [
        RunSpec(i, method, name, 0.3, k, seed=40 + i, steps=16, K=32)
        for i, (name, method, k) in enumerate(
            [("exp3", "latent", 3), ("exp3s", "effect", 2), ("alp_greedy", "random", 3),
             ("alp_prop", "latent", 3), ("exp3s", "latent", 3)]
        )
    ]  # fmt: skip
    fast = LockstepEngine(small_data, specs, cfg).run()
    for i, spec in enumerate(specs):
        ref = run_reference(small_data, spec, cfg)
        np.testing.assert_array_equal(fast[i].chosen, ref.chosen)
        np.testing.assert_allclose(fast[i].lp, ref.lp, rtol=1e-3, atol=1e-6)
        np.testing.assert_allclose(fast[i].probes, ref.probes, rtol=1e-3, atol=1e-4)
