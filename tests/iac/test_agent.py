"""The IAC loop: seeded runs repeat, splits happen at the threshold, error lists per method."""

from __future__ import annotations

import dataclasses

import numpy as np

from latentim.config.iac import IACConfig
from latentim.iac.agent import LoopParams, build_agent
from latentim.iac.evaluation import run_with_evaluation

SMALL = IACConfig(
    n_iterations=400,
    split_threshold=100,
    training_sizes=[100, 400],
    n_test_sets=2,
    test_set_size=200,
)


def test_seeded_run_is_identical_twice() -> None:
    a = run_with_evaluation(SMALL, "pe", seed=3)
    b = run_with_evaluation(SMALL, "pe", seed=3)
    np.testing.assert_array_equal(a.sm, b.sm)
    np.testing.assert_array_equal(a.test_mse, b.test_mse)
    assert a.regions == b.regions
    c = run_with_evaluation(SMALL, "pe", seed=4)
    assert not np.array_equal(a.sm, c.sm)


def test_the_loop_takes_every_parameter_from_the_config() -> None:
    config = IACConfig(
        n_candidates=7,
        epsilon=0.1,
        theta=11,
        tau=3,
        split_threshold=50,
        lp_divisor="window",
        candidate_position="current",
        pe_child_errors="empty",
    )
    for method, child_errors in (("pe", "empty"), ("v", "inherit")):
        params = build_agent(config, method, seed=0).params
        assert params.child_errors == child_errors
        for f in dataclasses.fields(LoopParams):
            if f.name != "child_errors":
                assert getattr(params, f.name) == getattr(config, f.name), f.name
            assert f.default is dataclasses.MISSING, f"{f.name}: defaults live in IACConfig"


def test_methods_coincide_until_the_first_split() -> None:
    pe, v = build_agent(SMALL, "pe", seed=1), build_agent(SMALL, "v", seed=1)
    pe.run(100)
    v.run(100)
    # after exactly threshold exemplars nobody has split yet (5.4.3)
    assert len(pe.tree) == len(v.tree) == 1
    np.testing.assert_array_equal(pe.sm[:100], v.sm[:100])
    pe.run(1)
    v.run(1)
    assert pe.tree.n_splits == v.tree.n_splits == 1
    assert pe.tree.regions[0].split_at == 100


def test_v_children_inherit_the_parent_errors_pe_children_their_own() -> None:
    v = build_agent(SMALL, "v", seed=2)
    v.run(101)
    root = v.tree.regions[0]
    assert len(root.errors) == 99  # the very first exemplar had no expert to predict it
    for child in (v.tree.regions[1], v.tree.regions[2]):
        assert child.errors[: child.n_initial_errors] == root.errors
    pe = build_agent(SMALL, "pe", seed=2)
    pe.run(101)
    kids = pe.tree.regions[1:]
    sizes = [len(c.exemplars) for c in kids]
    # each child's list: its online errors (one per exemplar but its first) + 1 live error
    assert sum(c.n_initial_errors for c in kids) == 100 - 2
    assert sum(sizes) == 101
    for c in kids:
        assert c.n_initial_errors == len(c.exemplars) - 1 - len(c.live_errors)


def test_every_exemplar_is_in_exactly_one_leaf_and_leaves_below_threshold() -> None:
    agent = build_agent(SMALL, "pe", seed=0)
    agent.run(400)
    held = sorted(i for r in agent.tree.leaves for i in r.exemplars)
    assert held == list(range(400))
    assert max(len(r.exemplars) for r in agent.tree.leaves) <= SMALL.split_threshold
    # exemplars sit in the leaf their SM vector routes to
    for r in agent.tree.leaves:
        if r.exemplars:
            assert (agent.tree.leaf_of(agent.sm[r.exemplars]) == r.id).all()


def test_greedy_choice_takes_the_leaf_with_the_largest_lp() -> None:
    cfg = SMALL.model_copy(update={"epsilon": 0.0})
    agent = build_agent(cfg, "v", seed=0)
    agent.run(150)
    leaves = agent.tree.leaves
    for r, lp in zip(leaves, np.linspace(-1, 1, len(leaves)), strict=True):
        r.learning_progress = float(lp)
    best = max(leaves, key=lambda r: r.learning_progress).id
    chosen = [agent.choose()[1] for _ in range(50)]
    assert set(chosen) == {best}


def test_current_position_mode_follows_the_robot() -> None:
    cfg = SMALL.model_copy(update={"candidate_position": "current"})
    agent = build_agent(cfg, "v", seed=0)
    agent.run(50)
    np.testing.assert_array_equal(agent.sm[1:50, 3:], agent.outcome[:49])
