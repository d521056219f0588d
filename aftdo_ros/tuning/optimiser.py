"""The one tuning procedure: seeded differential evolution, then a +-30 % pattern search.

For a budget of ``N`` cost evaluations (every family gets the same ``N``):

1. the built-in defaults (``x = 0``) are scored (1 evaluation, part of the budget);
2. ``scipy.optimize.differential_evolution`` (strategy ``best1bin``, Latin
   hypercube start with the defaults as one member, ``updating='deferred'``
   so the result does not depend on the number of workers, no gradient
   polish, the given seed) over the log-space bounds of
   :class:`~aftdo_ros.tuning.space.Space`, with a population of
   ``POP_PER_PARAM`` (2) members per parameter (at least 5, scipy's minimum)
   and as many whole generations as ``N - 1 - N_pattern`` evaluations allow;
3. a pattern search on what is left of the budget (at least ``N_pattern``,
   ``PATTERN_SHARE`` (40 %) of ``N`` and at least one sweep, ``2 x params``):
   each parameter in turn at 0.7 and 1.3 times its
   value, a change kept when it lowers the cost, sweeps repeated until one
   changes nothing or the budget is spent. This is the move ``aftdo tune
   --check`` tries, so a tuning that finishes its sweep passes that check on
   the training cost.

Every evaluation is memoised on the rounded values it flies, and counted.
"""
import math
import multiprocessing
import time

import numpy as np
from scipy import optimize
from scipy.stats import qmc

from aftdo_ros.tuning.objective import Objective

#: Population members per tuned parameter (the population is at least 5).
POP_PER_PARAM = 2
#: Share of the budget kept for the pattern search.
PATTERN_SHARE = 0.4
#: Relative steps of the pattern search (and of ``--check``).
STEPS = (0.7, 1.3)
#: The optimiser's name in the provenance.
OPTIMISER = 'scipy.optimize.differential_evolution (best1bin) + pattern search x0.7/x1.3'


class Budget(Exception):
    """Raised inside the search when the evaluation budget is spent."""


class Counted:
    """``f(x)``: the mean training cost of the values of log-space ``x``, memoised and
    counted against ``budget`` (raises :class:`Budget` when it is spent).

    ``workers > 1``: :meth:`map` (the differential evolution's map) scores the new
    candidates of a generation in a pool of processes; the order of the
    bookkeeping, and so the result, is the same for any number of workers.
    """

    def __init__(self, space, objective: Objective, budget: int, workers: int = 1) -> None:
        self.space = space
        self.objective = objective
        self.budget = int(budget)
        self.workers = int(workers)
        self.memo = {}
        self.count = 0
        self.best = (math.inf, None)
        self.history = []
        self._pool = None

    def _record(self, key: tuple, c: float) -> None:
        self.memo[key] = c
        self.history.append(c)
        if c < self.best[0]:
            self.best = (c, np.array(key))

    def of_values(self, values) -> float:
        """Cost of the (rounded) parameter ``values``."""
        key = tuple(float(v) for v in values)
        if key in self.memo:
            return self.memo[key]
        if self.count >= self.budget:
            raise Budget()
        self.count += 1
        gains, observers = self.space.sections(values)
        self._record(key, self.objective.cost(gains, observers))
        return self.memo[key]

    def __call__(self, x) -> float:
        """Cost of log-space ``x`` (a spent budget scores inf)."""
        try:
            return self.of_values(self.space.values(x))
        except Budget:
            return math.inf

    def map(self, func, xs) -> list:
        """The differential evolution's map: the cost of every ``x`` of ``xs`` (``func``
        is this object); new candidates beyond the budget score inf."""
        keys = [tuple(float(v) for v in self.space.values(x)) for x in xs]
        todo = []
        for key in keys:
            if key not in self.memo and key not in todo:
                todo.append(key)
        todo = todo[:max(self.budget - self.count, 0)]
        if self.workers > 1 and len(todo) > 1:
            if self._pool is None:
                self._pool = multiprocessing.get_context('fork').Pool(
                    self.workers, initializer=_worker_init, initargs=(self.space,
                                                                      self.objective))
            costs = self._pool.map(_worker_cost, todo)
        else:
            costs = [self.objective.cost(*self.space.sections(k)) for k in todo]
        for key, c in zip(todo, costs):
            self.count += 1
            self._record(key, float(c))
        return [self.memo.get(key, math.inf) for key in keys]

    def close(self) -> None:
        """End the pool of workers (if any)."""
        if self._pool is not None:
            self._pool.close()
            self._pool.join()
            self._pool = None


_WORKER = {}


def _worker_init(space, objective) -> None:
    _WORKER['space'], _WORKER['objective'] = space, objective


def _worker_cost(key: tuple) -> float:
    return _WORKER['objective'].cost(*_WORKER['space'].sections(key))


def _plan(budget: int, n_params: int) -> tuple:
    """``(population, generations, pattern)``: the evaluation split of ``budget``: the
    pattern search keeps :data:`PATTERN_SHARE` of it (at least one sweep, ``2 n``), the
    differential evolution whole generations of the rest."""
    pattern = max(2 * n_params, int(round(PATTERN_SHARE * budget)))
    pop = max(5, POP_PER_PARAM * n_params)
    gens = (budget - 1 - pattern) // pop - 1
    if gens < 0:
        return 0, 0, max(budget - 1, 0)
    return pop, gens, budget - 1 - pop * (gens + 1)


def pattern_search(f: Counted, values: np.ndarray, cost: float) -> tuple:
    """Sweeps of ``values[i] * step`` for each parameter ``i`` and step of :data:`STEPS`
    until one sweep changes nothing or the budget is spent; ``(values, cost, sweeps)``."""
    values = np.array(values, dtype=float)
    sweeps = 0
    while True:
        changed = False
        for i in range(len(values)):
            for step in STEPS:
                trial = values.copy()
                trial[i] = values[i] * step
                lo, hi = f.space.params[i].bounds
                x_i = math.log(trial[i] / f.space.params[i].default)
                if not lo - 1e-12 <= x_i <= hi + 1e-12:
                    continue
                trial = f.space.values(f.space.x_of(trial))
                try:
                    c = f.of_values(trial)
                except Budget:
                    return values, cost, sweeps
                if c < cost:
                    values, cost, changed = trial, c, True
        sweeps += 1
        if not changed:
            return values, cost, sweeps


def tune(space, objective: Objective, budget: int, seed: int, workers: int = 1) -> dict:
    """Run the procedure of the module docstring; return the result and its record.

    Parameters
    ----------
    space : Space
        The family's tunable parameters.
    objective : Objective
        The training cost.
    budget : int
        Cost evaluations (>= 1), defaults included.
    seed : int
        Seed of the differential evolution.
    workers : int
        Evaluations in parallel in the differential evolution (``workers`` of scipy;
        the result is the same for any number).

    Returns
    -------
    dict
        ``values`` (the tuned parameters), ``cost_default``, ``cost_tuned``,
        ``evaluations``, ``generations``, ``population``, ``pattern_sweeps``,
        ``wall_time_s``, ``history`` (every evaluated cost, in order).
    """
    t0 = time.perf_counter()
    n = len(space.params)
    f = Counted(space, objective, budget, workers)
    x_default = np.zeros(n)
    defaults = space.values(x_default)
    cost_default = f.of_values(defaults)
    pop, gens, _ = _plan(budget, n)
    best_v, best_c = defaults, cost_default
    try:
        if pop:
            lo, hi = np.array(space.bounds).T
            init = qmc.scale(qmc.LatinHypercube(d=n, rng=int(seed)).random(pop), lo, hi)
            init[0] = x_default
            optimize.differential_evolution(
                f, space.bounds, maxiter=gens, init=init, rng=int(seed), polish=False,
                tol=0.0, atol=0.0, updating='deferred', workers=f.map)
            best_c, best_v = f.best
        values, cost, sweeps = pattern_search(f, best_v, best_c)
    finally:
        f.close()
    return {'values': [float(v) for v in values], 'cost_default': float(cost_default),
            'cost_tuned': float(cost), 'evaluations': f.count, 'population': pop,
            'generations': gens, 'pattern_sweeps': sweeps, 'seed': int(seed),
            'wall_time_s': time.perf_counter() - t0, 'history': list(f.history)}
