"""``aftdo tune``: tune one family and write its gains file; check a gains file.

:func:`tune_family` runs the procedure (``tuning.optimiser``) on the training
cost (``tuning.objective``) and returns the gains file's content (the tuned
gains per loop, the observer's tuned parameters, and the provenance: cost
before and after, training scenarios and seeds, budget, optimiser and seed,
package version, git commit, date). :func:`check` scores a gains file with
each tuned parameter at 0.7 and 1.3 times its value, one at a time, and with
each other observer the family's law can use (its shipped parameters), and
says whether any of them lowers the cost by more than a tolerance, or, keeping
the constraints (``objective.feasible``), the mean overshoot of the fault
cases by more than 10 % (docs/tuning.md#check).
"""
import datetime
import math
from pathlib import Path
import platform
import subprocess

import scipy

from aftdo_ros import __version__
from aftdo_ros.core import checks, gainfiles, registry
from aftdo_ros.core.errors import ConfigError
from aftdo_ros.tuning import objective as obj
from aftdo_ros.tuning.optimiser import OPTIMISER, POP_PER_PARAM, STEPS, tune
from aftdo_ros.tuning.space import BOUND_FACTOR, DIGITS, USES_ESTIMATE, Space, rounded

#: Largest cost decrease (fraction) a +-30 % change or another observer may bring.
COST_TOLERANCE = 0.01
#: Largest decrease of the mean overshoot (fraction) a simple retune may bring (issue 20).
OVERSHOOT_TOLERANCE = 0.10


def git_commit(folder) -> str | None:
    """The git commit of ``folder``'s checkout (``+dirty`` with local changes), or None."""
    try:
        head = subprocess.run(['git', '-C', str(folder), 'rev-parse', 'HEAD'],
                              capture_output=True, text=True, timeout=10)
        if head.returncode != 0:
            return None
        dirty = subprocess.run(['git', '-C', str(folder), 'status', '--porcelain',
                                '--untracked-files=no'], capture_output=True, text=True,
                               timeout=10)
        return head.stdout.strip() + ('+dirty' if dirty.stdout.strip() else '')
    except (OSError, subprocess.SubprocessError):
        return None


def _observer(family: str, observer) -> str:
    name = registry.check_observer(observer, family, 'tune: --observer')
    if family not in USES_ESTIMATE and name != 'none':
        raise ConfigError(f'tune: --observer: the {family} law uses no disturbance '
                          f'estimate (use none or leave it out)')
    return name


def tune_family(family: str, observer=None, budget: int = 200, seed: int = 0,
                duration=None, scenarios=obj.TRAINING_SCENARIOS, seeds=obj.TRAINING_SEEDS,
                workers: int = 1) -> dict:
    """Tune ``family`` (with ``observer``, default its own) and return the gains file's
    content (``core.gainfiles`` format).

    Parameters
    ----------
    family : str
        A controller family.
    observer : str, optional
        The observer it flies with (default ``registry.DEFAULT_OBSERVER``).
    budget : int
        Cost evaluations (>= 1), the same for every family.
    seed : int
        Seed of the differential evolution.
    duration : float, optional
        Shorten every training case to this many seconds (tests).
    scenarios, seeds : sequence
        Training scenarios and seeds (default :data:`objective.TRAINING_SCENARIOS`,
        :data:`objective.TRAINING_SEEDS`).
    workers : int
        Processes scoring a generation (the result does not depend on it).
    """
    family, observer, budget, workers = arguments(family, observer, budget, workers)
    commit = git_commit(Path(__file__).resolve().parent)    # the code the tuning starts with
    cases = obj.training_cases(scenarios, seeds, duration=duration)
    space = Space(family, observer, cases[0])
    objective = obj.Objective(family, observer, cases)
    res = tune(space, objective, budget, seed, workers=workers)
    gains, observers = space.sections(res['values'])
    gains = {loop: g for loop, g in gains.items() if g}
    date = datetime.datetime.now(datetime.timezone.utc).replace(microsecond=0)
    content = {
        'family': family, 'preset': space.preset, 'observer': observer,
        'gains': gains, 'observers': observers,
        'provenance': {
            'cost_default': round(res['cost_default'], 6),
            'cost_tuned': round(res['cost_tuned'], 6),
            'training': {'scenarios': list(scenarios), 'seeds': [int(s) for s in seeds],
                         'duration_s': None if duration is None else float(duration),
                         'noise_scale': 1.0, 'model': 'scenario', 'estimator': 'shared'},
            'cost': {'definition': 'docs/tuning.md#cost', 'weights': dict(obj.WEIGHTS)},
            'parameters': space.describe(),
            'bound_factor': BOUND_FACTOR, 'digits': DIGITS,
            'budget': budget, 'evaluations': res['evaluations'],
            'optimiser': {'name': OPTIMISER, 'seed': int(seed),
                          'population': res['population'],
                          'generations': res['generations'],
                          'pop_per_param': POP_PER_PARAM,
                          'pattern_sweeps': res['pattern_sweeps'],
                          'scipy': scipy.__version__, 'workers': workers},
            'package_version': __version__,
            'git_commit': commit,
            'python': platform.python_version(),
            'date': date.isoformat(),
            'wall_time_s': round(res['wall_time_s'], 1),
        },
    }
    return content


def arguments(family: str, observer, budget, workers) -> tuple:
    """Checked ``(family, observer, budget, workers)`` of a tuning (ConfigError naming the
    bad one)."""
    family = registry.check_controller(family, 'tune: family')
    return family, _observer(family, observer), _positive(budget, 'budget'), \
        _positive(workers, 'workers')


def _positive(value, name: str) -> int:
    return checks.integer(value, f'tune: --{name}', lo=1)


def header(content: dict) -> str:
    """The comment lines on top of a written gains file."""
    p = content['provenance']
    return (f'Tuned gains of the {content["family"]} family (observer '
            f'{content["observer"]}), preset {content["preset"]}: written by aftdo tune\n'
            f'(docs/tuning.md). Training cost {p["cost_default"]:.4f} (built-in defaults) -> '
            f'{p["cost_tuned"]:.4f}.\nRe-run: aftdo tune {content["family"]} --budget '
            f'{p["budget"]} --seed {p["optimiser"]["seed"]} --out <this file>')


def check(path, family=None, duration=None, tolerance: float = COST_TOLERANCE,
          overshoot_tolerance: float = OVERSHOOT_TOLERANCE, gains_dir=None) -> dict:
    """Score the gains file ``path`` against its +-30 % neighbours and other observers.

    Parameters
    ----------
    path : path
        A gains file (``core.gainfiles``); ``family`` (optional) must match it.
    duration : float, optional
        Shorten the training cases (tests); default the file's training duration.
    tolerance, overshoot_tolerance : float
        A variant fails the check when its cost is below ``(1 - tolerance)`` times the
        file's, or when it keeps the constraints in every flight and its mean
        overshoot is below ``(1 - overshoot_tolerance)`` times the file's.
    gains_dir : path, optional
        Folder of the shipped files giving the other observers' parameters.

    Returns
    -------
    dict
        ``family``, ``observer``, ``file``, ``base`` (summary), ``rows`` (one per
        variant: name, cost, change of cost and of overshoot, ``beats``), ``ok``.
    """
    data = gainfiles.read(path)
    if family is not None and registry.check_controller(family, 'tune: family') \
            != data['family']:
        raise ConfigError(f'tune --check: {path} is the file of {data["family"]!r}, '
                          f'not of {family!r}')
    family, observer = data['family'], data['observer']
    train = data['provenance'].get('training') or {}
    if duration is None:
        duration = train.get('duration_s')
    cases = obj.training_cases(train.get('scenarios') or obj.TRAINING_SCENARIOS,
                               train.get('seeds') or obj.TRAINING_SEEDS, duration=duration)
    if cases[0].params.name != data['preset']:
        raise ConfigError(f'tune --check: {path} is tuned for preset {data["preset"]!r}, '
                          f'the training cases fly {cases[0].params.name!r}')
    space = Space(family, observer, cases[0])
    values = space.from_sections(data['gains'], data['observers'])
    base_obj = obj.Objective(family, observer, cases)

    def score(objective, vals):
        g, o = space.sections(vals)
        return obj.summary(objective.flights(g, o, metrics=True))

    base = score(base_obj, values)
    rows = []
    for i, p in enumerate(space.params):
        for step in STEPS:
            vals = values.copy()
            vals[i] = rounded(values[i] * step)
            rows.append(dict(score(base_obj, vals), variant=f'{p.name} x{step:g}'))
    if family in USES_ESTIMATE:
        shipped_obs = gainfiles.apply(data['preset'], {}, {}, gains_dir)[1]
        for other in registry.OBSERVERS:
            if other == observer:
                continue
            o = obj.Objective(family, other, cases, base_observers=shipped_obs)
            g, _ = space.sections(values)
            s = obj.summary(o.flights(g, {}, metrics=True))
            rows.append(dict(s, variant=f'observer {other}'))
    ok = True
    for row in rows:
        row['cost_change_pct'] = 100.0 * (row['cost'] / base['cost'] - 1.0)
        ob, bo = row.get('overshoot_pct'), base.get('overshoot_pct')
        row['overshoot_change_pct'] = (None if ob is None or not bo
                                       else 100.0 * (ob / bo - 1.0))
        row['beats_cost'] = bool(row['cost'] < (1.0 - tolerance) * base['cost'])
        row['beats_overshoot'] = bool(row['feasible'] and row['overshoot_change_pct'] is not None
                                      and row['overshoot_change_pct']
                                      < -100.0 * overshoot_tolerance)
        beats = row['beats_cost'] or row['beats_overshoot']
        row['beats'] = bool(beats)
        ok = ok and not beats
    return {'family': family, 'observer': observer, 'file': str(path),
            'preset': data['preset'], 'tolerance': tolerance,
            'overshoot_tolerance': overshoot_tolerance,
            'file_cost': data['provenance'].get('cost_tuned'), 'base': base, 'rows': rows,
            'ok': bool(ok), 'cases': len(cases),
            'reproduced': _same(data['provenance'].get('cost_tuned'), base['cost'])}


def _same(recorded, now) -> bool | None:
    """The file's recorded cost equals the cost scored now (to its 6 decimals)."""
    if recorded is None:
        return None
    return bool(math.isclose(float(recorded), round(float(now), 6), abs_tol=2e-6))
