"""Region selection strategies (Sections 6.6 and 8.4.3), one interface.

A strategy sees the step, every region's current LP and a generator keyed by (run, step),
and returns a region. Adding one is a few lines, e.g. a softmax on LP:

>>> class Softmax:
...     def __init__(self, temperature: float) -> None:
...         self.temperature = temperature
...     def select(self, step: int, lp: np.ndarray, rng: np.random.Generator) -> int:
...         z = np.nan_to_num(lp, nan=0.0) / self.temperature
...         p = np.exp(z - z.max())
...         return int(rng.choice(len(lp), p=p / p.sum()))
>>> register_strategy("softmax", lambda spec: Softmax(0.01))
>>> Softmax(0.01).select(0, np.array([0.0, 1.0]), np.random.default_rng(0))
1
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal, Protocol, runtime_checkable

import numpy as np

from latentim.config.exploration import check_epsilon
from latentim.config.teachers import TeachersConfig
from latentim.exploration.teachers import (
    AlpGreedy,
    AlpProportional,
    Exp3Params,
    Exp3Teacher,
)
from latentim.plugins import checked_choice, plugin_raised


@runtime_checkable
class SelectionStrategy(Protocol):
    """Chooses the region to explore at an exploration step."""

    def select(self, step: int, lp: np.ndarray, rng: np.random.Generator) -> int:
        """``lp``: one value per region (NaN = undefined); ``rng``: this step's stream."""
        ...


TieBreak = Literal["random", "lowest"]


def greedy(lp: np.ndarray, rng: np.random.Generator, tie_break: TieBreak = "random") -> int:
    """The region of maximal LP; NaN (undefined LP) counts as +inf, so it is tried first."""
    values = np.where(np.isnan(lp), np.inf, lp)
    best = np.flatnonzero(values == values.max())
    if len(best) == 1 or tie_break == "lowest":
        return int(best[0])
    return int(best[rng.integers(len(best))])


@dataclass(frozen=True)
class EpsilonGreedy:
    """IME (6.6): with probability epsilon a uniformly random region, else the max-LP one."""

    epsilon: float
    tie_break: TieBreak = "random"

    def __post_init__(self) -> None:
        check_epsilon(self.epsilon)

    def select(self, step: int, lp: np.ndarray, rng: np.random.Generator) -> int:
        # The uniform draw happens every step, so a run's stream does not depend on epsilon.
        if rng.random() < self.epsilon:
            return int(rng.integers(len(lp)))
        return greedy(lp, rng, self.tie_break)


@dataclass(frozen=True)
class FixedCurriculum:
    """FC (8.4.3): region = exploration step mod number of regions."""

    def select(self, step: int, lp: np.ndarray, rng: np.random.Generator) -> int:
        return step % len(lp)


@dataclass(frozen=True)
class SingleGoal:
    """SGS (8.4.3): the same region throughout."""

    region: int

    def select(self, step: int, lp: np.ndarray, rng: np.random.Generator) -> int:
        if not 0 <= self.region < len(lp):
            raise ValueError(f"sgs_region = {self.region} but the run has {len(lp)} regions")
        return self.region


@dataclass(frozen=True)
class RandomSelection:
    """Uniformly random region every step (IME with epsilon = 1, without the LP)."""

    def select(self, step: int, lp: np.ndarray, rng: np.random.Generator) -> int:
        return int(rng.integers(len(lp)))


class _SpecLike(Protocol):
    @property
    def epsilon(self) -> float: ...
    @property
    def sgs_region(self) -> int: ...


StrategyFactory = Callable[[_SpecLike], SelectionStrategy]
TeacherFactory = Callable[[TeachersConfig, TieBreak], SelectionStrategy]

# The teachers that are not the thesis's (latentim.exploration.teachers, docs/teachers.md):
# built from ``exploration.teachers`` rather than from the run spec.
TEACHERS: dict[str, TeacherFactory] = {
    "exp3": lambda cfg, tie_break: Exp3Teacher(Exp3Params.exp3(cfg)),
    "exp3s": lambda cfg, tie_break: Exp3Teacher(Exp3Params.exp3s(cfg)),
    "alp_greedy": lambda cfg, tie_break: AlpGreedy(cfg.alp_random_share, tie_break),
    "alp_prop": lambda cfg, tie_break: AlpProportional(cfg.alp_random_share),
}


@dataclass(frozen=True)
class _TeacherEntry:
    """A teacher's entry in :data:`STRATEGIES`: called with a spec alone (as a plug-in's
    factory is), it builds the teacher with the default ``exploration.teachers``."""

    name: str

    def __call__(self, spec: _SpecLike) -> SelectionStrategy:
        return TEACHERS[self.name](TeachersConfig(), "random")


STRATEGIES: dict[str, StrategyFactory] = {
    "ime": lambda spec: EpsilonGreedy(spec.epsilon),
    "fc": lambda spec: FixedCurriculum(),
    "sgs": lambda spec: SingleGoal(spec.sgs_region),
    "random": lambda spec: RandomSelection(),
    **{name: _TeacherEntry(name) for name in TEACHERS},
}


BUILTIN_STRATEGIES = frozenset(STRATEGIES)


def register_strategy(name: str, factory: StrategyFactory) -> None:
    """Make ``name`` usable as a run's strategy; ``factory(run_spec)`` builds it.

    A plug-in module calls this on import (docs/plugins.md); a strategy registered in a
    script travels to the worker processes with the jobs.
    """
    from latentim.plugins import check_part_name

    check_part_name("strategy", name)
    STRATEGIES[name] = factory


def strategy_names() -> tuple[str, ...]:
    """The names :func:`make_strategy` knows: the built-in strategies, then registered ones."""
    return tuple(STRATEGIES)


def select_region(
    name: str, strategy: SelectionStrategy, step: int, lp: np.ndarray, rng: np.random.Generator
) -> int:
    """``strategy.select(...)``, checked: an int region index in 0..len(lp)-1, or a
    PluginError naming the strategy, ``select`` and the value (or what it raised)."""
    try:
        value = strategy.select(step, lp, rng)
    except Exception as exc:
        if name in BUILTIN_STRATEGIES:
            raise  # ours: a bug, with its traceback under LATENTIM_DEBUG
        raise plugin_raised(f"strategy {name!r}", strategy, "select", exc) from exc
    return checked_choice(f"strategy {name!r}", strategy, value, len(lp))


def make_strategy(
    name: str,
    spec: _SpecLike,
    tie_break: TieBreak = "random",
    teachers: TeachersConfig | None = None,
) -> SelectionStrategy:
    """The strategy ``name`` for a run (``spec`` gives epsilon and sgs_region; ``teachers``
    the parameters of the teachers of :data:`TEACHERS`, None: their defaults).

    A new object for every call: a teacher with a history (EXP3) keeps one run's."""
    if name not in STRATEGIES:
        raise ValueError(f"strategy {name!r} is unknown; known: {', '.join(sorted(STRATEGIES))}")
    factory = STRATEGIES[name]
    if isinstance(factory, _TeacherEntry):
        return TEACHERS[name](teachers or TeachersConfig(), tie_break)
    strategy = factory(spec)
    if isinstance(strategy, EpsilonGreedy) and strategy.tie_break != tie_break:
        strategy = EpsilonGreedy(strategy.epsilon, tie_break)
    return strategy
