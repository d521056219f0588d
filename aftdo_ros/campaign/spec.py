"""Campaign files: parse, validate and expand into one run spec per flight.

A campaign file is a YAML mapping (``config/campaigns/<name>.yaml``)::

    name: loe_wind                 # optional, default the file stem
    description: text
    scenario: loe_sweep            # base scenario (name in config/scenarios or a path,
                                   # relative paths from the campaign file's folder)
    preset: realistic              # optional: vehicle preset (overrides the scenario's)
    estimator: shared              # optional: state estimator (overrides the scenario's)
    seed: 0                        # campaign seed (integer >= 0)
    seeds: 5                       # samples per grid point (random draws and noise seed)
    controllers:                   # names, or mappings {controller, observer, label}
      - aftdo
      - {controller: aftdo, observer: ndo, label: aftdo+ndo}
    axes:                          # grids, random draws, constants (see AXES)
      loe: [1.0, 0.9, 0.8, 0.7]    # grid: every value
      wind_speed: linspace(0, 8, 5)  # grid: 5 values from 0 to 8
      fault_time: uniform(7, 10)   # random: one draw per sample
      motor: [1, 2, 3, 4]
      post_fault: 8.0              # constant
    report: {heatmap: [loe, wind_speed], worst: 5}
    bags: {worst: 1, filter: 'loss_of_control'}   # optional kept bags

Grids multiply (every combination); each combination is flown ``seeds`` times
with fresh random draws. Sample ``i`` (one combination, one replicate) draws
its random axes and its scenario seed from
``numpy.random.default_rng(SeedSequence([seed, i]))``, so a sample's flight
never depends on the worker count, the scheduler or the order runs finish in.
Every controller flies the same samples (common random numbers).

Every error raises :class:`aftdo_ros.core.errors.ConfigError` naming the key,
before anything runs.
"""
from dataclasses import dataclass, field
import copy
import hashlib
import itertools
import json
import math
from pathlib import Path
import re
from typing import Any, Optional

import numpy as np

from aftdo_ros.core import paths
from aftdo_ros.core.checks import integer, is_finite_real
from aftdo_ros.core.errors import ConfigError
from aftdo_ros.core.faults.schedule import ACTUATOR_KINDS
from aftdo_ros.core.registry import (check_controller, check_estimator, check_observer,
                                     DEFAULT_OBSERVER)
from aftdo_ros.core.scenario import fault_specs, scenario_from_dict

KNOWN_KEYS = ('name', 'description', 'scenario', 'preset', 'estimator', 'seed', 'seeds',
              'controllers', 'axes', 'report', 'bags', 'notes')
REPORT_KEYS = ('heatmap', 'worst', 'bins')
BAG_KEYS = ('worst', 'filter', 'metric')

# name -> (domain (lo, hi), unit, meaning)
AXES = {
    'fault_time': ((0.0, math.inf), 's', 'start time of every fault of the base scenario'),
    'loe': ((0.0, 1.0), '', 'speed efficiency of every LOE fault (thrust = loe^2)'),
    'motor': ((1, 4), '', 'motor of the single actuator fault of the base scenario'),
    'bias': ((-math.inf, math.inf), 'channel units', 'value of every sensor_bias fault'),
    'noise_scale': ((0.0, math.inf), '', 'sensor noise scale: the scenario noise '
                    "section's scale (set) and the std of every sensor_noise fault "
                    '(multiplied)'),
    'wind_speed': ((0.0, math.inf), 'm/s', 'speed of the constant wind (replaces the '
                   "base scenario's constant wind; gusts and turbulence stay)"),
    'wind_heading': ((-math.inf, math.inf), 'deg', 'direction the constant wind blows '
                     'toward (world ENU, from +x toward +y)'),
    'duration': ((0.0, math.inf), 's', 'run length'),
    'post_fault': ((0.0, math.inf), 's', 'run length after the fault time '
                   '(duration = fault_time + post_fault)'),
    'omega_max': ((0.0, math.inf), 'rad/s', "top rotor speed (the scenario's "
                  'vehicle.omega_max: the plant and the nominal model)'),
}
#: Model-mismatch axes: factor x truth of one key of the scenario's ``model:`` section
#: (the controllers' and observers' nominal model; the plant keeps the preset).
MODEL_AXES = ('mass', 'inertia', 'k_f', 'k_m', 'motor_time_constant')
for _k in MODEL_AXES:
    AXES[f'model_{_k}'] = ((0.0, math.inf), 'x truth',
                           f'nominal-model factor on {_k} (scenario model.{_k})')
FAULT_AXIS = re.compile(r'^faults\[(\d+)\]\.([a-z_]+)$')
INTEGER_AXES = ('motor',)
DISTRIBUTIONS = {'uniform': 2, 'normal': 2, 'loguniform': 2, 'randint': 2}
GRIDS = {'linspace': 3}
_CALL = re.compile(r'^\s*([a-z_]+)\s*\((.*)\)\s*$')


@dataclass
class Axis:
    """One axis: a grid (``values``), a random draw (``dist``, ``args``) or a constant."""

    name: str
    kind: str                   # 'grid' | 'random' | 'constant'
    values: list = field(default_factory=list)
    dist: Optional[str] = None
    args: tuple = ()
    text: str = ''

    def draw(self, rng: np.random.Generator):
        """One random value (``kind == 'random'``)."""
        a, b = self.args
        if self.dist == 'uniform':
            v = float(rng.uniform(a, b))
        elif self.dist == 'normal':
            v = float(rng.normal(a, b))
        elif self.dist == 'loguniform':
            v = float(math.exp(rng.uniform(math.log(a), math.log(b))))
        else:   # randint, inclusive bounds
            v = int(rng.integers(int(a), int(b) + 1))
        return v


@dataclass
class Controller:
    """A controller family with its observer and the label used in tables."""

    controller: str
    observer: str
    label: str


@dataclass
class Campaign:
    """A validated campaign (see the module docstring)."""

    name: str
    description: str
    scenario: str
    base: dict
    preset: Optional[str]
    seed: int
    seeds: int
    controllers: list
    axes: list
    report: dict
    bags: dict
    source: str = ''

    @property
    def grid_axes(self) -> list:
        """Axes whose values multiply (in file order)."""
        return [a for a in self.axes if a.kind == 'grid']

    @property
    def n_samples(self) -> int:
        """Grid combinations times ``seeds``."""
        n = self.seeds
        for a in self.grid_axes:
            n *= len(a.values)
        return n

    @property
    def n_runs(self) -> int:
        """Samples times controllers."""
        return self.n_samples * len(self.controllers)

    @property
    def axis_names(self) -> list:
        """Axis names in file order."""
        return [a.name for a in self.axes]

    def runs(self) -> list:
        """Every run spec (see :func:`expand`)."""
        return expand(self)


# ------------------------------------------------------------------ parsing
def _number(text: str, where: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise ConfigError(f'{where}: {text.strip()!r} is not a number') from None
    if not math.isfinite(v):
        raise ConfigError(f'{where}: {text.strip()!r} is not finite')
    return v


def _in_domain(name: str, v, where: str) -> None:
    if name not in AXES:
        return
    lo, hi = AXES[name][0]
    if not lo <= v <= hi:
        raise ConfigError(f'{where}: value {v!r} outside the axis domain [{lo:g}, {hi:g}]')
    if name in INTEGER_AXES and float(v) != int(v):
        raise ConfigError(f'{where}: must be an integer, got {v!r}')


def _scalar(name: str, v, where: str):
    if not is_finite_real(v):
        if name in AXES or not isinstance(v, str):
            raise ConfigError(f'{where}: must be a number, got {v!r}')
        return v    # e.g. faults[2].channel: q (checked by the scenario parser)
    _in_domain(name, v, where)
    return int(v) if name in INTEGER_AXES else float(v)


def parse_axis(name: str, value: Any) -> Axis:
    """Parse one axis value: a list (grid), ``linspace(a, b, n)`` (grid),
    ``uniform(a, b)`` / ``normal(mean, std)`` / ``loguniform(a, b)`` /
    ``randint(lo, hi)`` (random) or a number (constant)."""
    where = f'axes.{name}'
    if name not in AXES:
        m = FAULT_AXIS.match(name)
        if m is None:
            raise ConfigError(f'{where}: unknown axis {name!r} (known: {", ".join(AXES)}, '
                              'or faults[i].key)')
    if isinstance(value, list):
        if not value:
            raise ConfigError(f'{where}: empty grid (give at least one value)')
        vals = [_scalar(name, v, f'{where}[{i}]') for i, v in enumerate(value)]
        return Axis(name, 'grid', values=vals, text=repr(value))
    if isinstance(value, str):
        m = _CALL.match(value)
        if m is None:
            raise ConfigError(f'{where}: cannot read {value!r} (a list, a number, or one of '
                              f'{", ".join(list(GRIDS) + list(DISTRIBUTIONS))}(...))')
        fn, argtext = m.group(1), m.group(2)
        if fn not in DISTRIBUTIONS and fn not in GRIDS:
            raise ConfigError(f'{where}: unknown distribution {fn!r} in {value!r} (known: '
                              f'{", ".join(list(DISTRIBUTIONS) + list(GRIDS))})')
        parts = [p for p in argtext.split(',')]
        want = DISTRIBUTIONS.get(fn, GRIDS.get(fn))
        if len(parts) != want or not all(p.strip() for p in parts):
            raise ConfigError(f'{where}: {fn} takes {want} numbers, got {value!r}')
        args = [_number(p, where) for p in parts]
        if fn == 'linspace':
            a, b, n = args
            if n != int(n) or n < 1:
                raise ConfigError(f'{where}: linspace count must be an integer >= 1, '
                                  f'got {value!r} (empty range)')
            vals = [float(v) for v in np.linspace(a, b, int(n))]
            vals = [_scalar(name, v, where) for v in vals]
            return Axis(name, 'grid', values=vals, text=value)
        a, b = args
        if fn == 'normal':
            if b <= 0:
                raise ConfigError(f'{where}: normal std must be > 0, got {value!r}')
            if name in AXES and (math.isfinite(AXES[name][0][0])
                                 or math.isfinite(AXES[name][0][1])):
                lo, hi = AXES[name][0]
                raise ConfigError(f'{where}: normal() is unbounded, axis {name} lives in '
                                  f'[{lo:g}, {hi:g}] (use uniform)')
        else:
            if not b > a:
                raise ConfigError(f'{where}: empty range in {value!r} (need low < high)')
            if fn == 'loguniform' and a <= 0:
                raise ConfigError(f'{where}: loguniform needs low > 0, got {value!r}')
            if fn == 'randint' and (a != int(a) or b != int(b)):
                raise ConfigError(f'{where}: randint bounds must be integers, got {value!r}')
            if name in INTEGER_AXES and fn != 'randint':
                raise ConfigError(f'{where}: axis {name} takes integers: use a list or '
                                  f'randint(lo, hi), got {value!r}')
            _in_domain(name, a, where)
            _in_domain(name, b, where)
        return Axis(name, 'random', dist=fn, args=(a, b), text=value)
    return Axis(name, 'constant', values=[_scalar(name, value, where)], text=repr(value))


def _controllers(v) -> list:
    if not isinstance(v, list) or not v:
        raise ConfigError('controllers: must be a non-empty list of controller names or '
                          'mappings {controller, observer, label}')
    out = []
    for i, c in enumerate(v):
        where = f'controllers[{i}]'
        if isinstance(c, str):
            c = {'controller': c}
        if not isinstance(c, dict) or 'controller' not in c:
            raise ConfigError(f'{where}: must be a name or a mapping with a controller')
        extra = set(c) - {'controller', 'observer', 'label'}
        if extra:
            raise ConfigError(f'{where}.{sorted(extra)[0]}: unknown key '
                              '(controller, observer, label)')
        name = check_controller(c['controller'], where)
        obs = check_observer(c.get('observer'), name, f'{where}.observer')
        label = str(c.get('label') or (name if obs == DEFAULT_OBSERVER[name]
                                       else f'{name}+{obs}'))
        out.append(Controller(name, obs, label))
    labels = [c.label for c in out]
    dup = sorted({x for x in labels if labels.count(x) > 1})
    if dup:
        raise ConfigError(f'controllers: label {dup[0]!r} used twice (give each a label)')
    return out


def _int(data: dict, key: str, default: int, lo: int) -> int:
    return integer(data.get(key, default), key, lo)


def load_base(scenario: str, folder: Optional[Path] = None) -> tuple:
    """The raw mapping of a base scenario and its resolved path."""
    cand = Path(scenario)
    if folder is not None and not cand.is_absolute() and (folder / cand).is_file():
        cand = folder / cand
    data, path = paths.load_yaml('scenarios', str(cand) if cand.is_file() else scenario)
    if not isinstance(data, dict):
        raise ConfigError(f'scenario {path.stem!r}: must be a mapping')
    data = copy.deepcopy(data)
    data.setdefault('name', path.stem)
    return data, path


def campaign_from_dict(data: Any, source: str = 'campaign',
                       folder: Optional[Path] = None) -> Campaign:
    """Validate a campaign mapping (module docstring); every run's scenario is
    built once here so that a bad value is refused before anything runs."""
    if not isinstance(data, dict):
        raise ConfigError(f'{source}: must be a mapping')
    for key in data:
        if key not in KNOWN_KEYS:
            raise ConfigError(f'{source}: unknown key {key!r} (known: {", ".join(KNOWN_KEYS)})')
    if 'scenario' not in data:
        raise ConfigError(f'{source}: scenario: required (base scenario name or path)')
    base, _ = load_base(str(data['scenario']), folder)
    preset = data.get('preset')
    if preset is not None:
        base['preset'] = str(preset)
    if data.get('estimator') is not None:
        base['estimator'] = check_estimator(data['estimator'], 'estimator')
    seed = _int(data, 'seed', 0, 0)
    seeds = _int(data, 'seeds', 1, 1)
    controllers = _controllers(data.get('controllers', ['aftdo']))
    axes_in = data.get('axes') or {}
    if not isinstance(axes_in, dict):
        raise ConfigError('axes: must be a mapping of axis name -> values')
    axes = [parse_axis(str(k), v) for k, v in axes_in.items()]
    names = [a.name for a in axes]
    if 'post_fault' in names and 'duration' in names:
        raise ConfigError('axes: give duration or post_fault, not both')
    report = data.get('report') or {}
    if not isinstance(report, dict):
        raise ConfigError('report: must be a mapping')
    for key in report:
        if key not in REPORT_KEYS:
            raise ConfigError(f'report.{key}: unknown key ({", ".join(REPORT_KEYS)})')
    heat = report.get('heatmap')
    if heat is not None:
        if not isinstance(heat, list) or len(heat) != 2 or heat[0] == heat[1]:
            raise ConfigError('report.heatmap: must name two different axes')
        for h in heat:
            if h not in names:
                raise ConfigError(f'report.heatmap: {h!r} is not an axis of this campaign')
            if next(a for a in axes if a.name == h).kind == 'constant':
                raise ConfigError(f'report.heatmap: axis {h!r} is a constant')
    worst = _int(report, 'worst', 5, 0)
    bins = _int(report, 'bins', 6, 1)
    bags = data.get('bags') or {}
    if not isinstance(bags, dict):
        raise ConfigError('bags: must be a mapping {worst, filter, metric}')
    for key in bags:
        if key not in BAG_KEYS:
            raise ConfigError(f'bags.{key}: unknown key ({", ".join(BAG_KEYS)})')
    bag_worst = _int(bags, 'worst', 0, 0)
    bag_filter = bags.get('filter')
    if bag_filter is not None and not isinstance(bag_filter, str):
        raise ConfigError('bags.filter: must be a pandas query string')
    metric = str(bags.get('metric', 'overshoot_pct'))
    camp = Campaign(
        name=str(data.get('name') or source), description=str(data.get('description', '')),
        scenario=str(data['scenario']), base=base, preset=preset, seed=seed, seeds=seeds,
        controllers=controllers, axes=axes,
        report={'heatmap': heat, 'worst': worst, 'bins': bins},
        bags={'worst': bag_worst, 'filter': bag_filter, 'metric': metric}, source=source)
    _check_applicable(camp)
    for s in samples(camp):
        if s.replicate == 0:        # one scenario per grid combination (~5 ms each)
            scenario_for(camp, s)   # raises ConfigError naming the axis
    return camp


def load_campaign(name_or_path: str) -> Campaign:
    """Load and validate a campaign by name (``config/campaigns/``) or path."""
    data, path = paths.load_yaml('campaigns', name_or_path)
    return campaign_from_dict(data, source=path.stem, folder=Path(path).resolve().parent)


# ---------------------------------------------------------------- applying
def _check_applicable(camp: Campaign) -> None:
    faults = fault_specs(camp.base.get('faults'), 'faults')   # the one fault parser
    kinds = [f.kind for f in faults]
    for a in camp.axes:
        where = f'axes.{a.name}'
        if a.name in ('fault_time', 'post_fault') and not faults:
            raise ConfigError(f'{where}: the base scenario has no faults')
        if a.name == 'loe' and 'loe' not in kinds:
            raise ConfigError(f'{where}: the base scenario has no loe fault')
        if a.name == 'bias' and 'sensor_bias' not in kinds:
            raise ConfigError(f'{where}: the base scenario has no sensor_bias fault')
        if (a.name == 'noise_scale' and 'sensor_noise' not in kinds
                and not camp.base.get('noise')):
            raise ConfigError(f'{where}: the base scenario has no noise section and no '
                              'sensor_noise fault')
        if a.name == 'motor' and sum(k in ACTUATOR_KINDS for k in kinds) != 1:
            raise ConfigError(f'{where}: the base scenario must have exactly one actuator '
                              f'fault (it has {sum(k in ACTUATOR_KINDS for k in kinds)})')
        m = FAULT_AXIS.match(a.name)
        if m and int(m.group(1)) >= len(faults):
            raise ConfigError(f'{where}: the base scenario has {len(faults)} faults')


def apply_axes(base: dict, values: dict) -> dict:
    """A copy of the scenario mapping ``base`` with the axis ``values`` applied."""
    sc = copy.deepcopy(base)
    faults = sc.get('faults') or []
    if isinstance(faults, dict):
        faults = [faults]
    sc['faults'] = faults
    for name, v in values.items():
        m = FAULT_AXIS.match(name)
        if m:
            faults[int(m.group(1))][m.group(2)] = v
        elif name == 'fault_time':
            for f in faults:
                f['start'] = float(v)
        elif name == 'loe':
            for f in faults:
                if f.get('kind') == 'loe':
                    f['efficiency'] = float(v)
        elif name == 'motor':
            for f in faults:
                if f.get('kind') in ACTUATOR_KINDS:
                    f['motor'] = int(v)
        elif name == 'bias':
            for f in faults:
                if f.get('kind') == 'sensor_bias':
                    f['value'] = float(v)
        elif name == 'noise_scale':
            for f in faults:
                if f.get('kind') == 'sensor_noise':
                    f['value'] = float(f['value']) * float(v)
            if isinstance(sc.get('noise'), dict) and sc['noise']:
                sc['noise']['scale'] = float(v)
        elif name.startswith('model_'):
            model = sc.get('model')
            sc['model'] = model = dict(model) if isinstance(model, dict) else {}
            model[name[len('model_'):]] = float(v)
        elif name == 'duration':
            sc['duration'] = float(v)
        elif name == 'omega_max':
            veh = sc.get('vehicle')
            sc['vehicle'] = veh = dict(veh) if isinstance(veh, dict) else {}
            veh['omega_max'] = float(v)
    if 'wind_speed' in values or 'wind_heading' in values:
        wind = sc.get('wind') or []
        if isinstance(wind, dict):
            wind = [wind]
        const = [w for w in wind if w.get('kind') == 'constant']
        others = [w for w in wind if w.get('kind') != 'constant']
        v0 = np.array(const[0].get('velocity', [0.0, 0.0, 0.0]), float) if const else np.zeros(3)
        speed = float(values.get('wind_speed', math.hypot(v0[0], v0[1])))
        heading = (math.radians(float(values['wind_heading'])) if 'wind_heading' in values
                   else math.atan2(v0[1], v0[0]))
        sc['wind'] = [{'kind': 'constant', 'velocity': [speed * math.cos(heading),
                                                        speed * math.sin(heading),
                                                        float(v0[2])]}] + others
    if 'post_fault' in values:
        # the file format's start (default 0 s); the spec is validated by scenario_for
        t_f = min(float(f.get('start', 0.0)) for f in faults)
        sc['duration'] = t_f + float(values['post_fault'])
    return sc


@dataclass
class Sample:
    """One point of the campaign: grid combination, replicate, draws and seed."""

    index: int
    replicate: int
    values: dict
    seed: int


def samples(camp: Campaign) -> list:
    """Every sample, index order: grid combinations (first axis slowest), then
    replicates. Random axes are drawn in file order from
    ``default_rng(SeedSequence([camp.seed, index]))``; the scenario seed is the
    first 31 bits of that sequence's state."""
    grids = camp.grid_axes
    combos = list(itertools.product(*[a.values for a in grids])) if grids else [()]
    out = []
    i = 0
    for combo in combos:
        grid_vals = dict(zip([a.name for a in grids], combo))
        for r in range(camp.seeds):
            ss = np.random.SeedSequence([camp.seed, i])
            seed = int(ss.generate_state(1, np.uint32)[0] & 0x7FFFFFFF)
            rng = np.random.default_rng(ss)
            vals = {}
            for a in camp.axes:
                if a.kind == 'grid':
                    vals[a.name] = grid_vals[a.name]
                elif a.kind == 'constant':
                    vals[a.name] = a.values[0]
                else:
                    vals[a.name] = a.draw(rng)
            out.append(Sample(index=i, replicate=r, values=vals, seed=seed))
            i += 1
    return out


def scenario_mapping(camp: Campaign, sample: Sample) -> dict:
    """The full scenario mapping of one sample (base + axes, seed, name)."""
    sc = apply_axes(camp.base, sample.values)
    sc['seed'] = int(sample.seed)
    sc['name'] = f"{camp.base.get('name', 'scenario')}.{camp.name}.s{sample.index}"
    return sc


def scenario_for(camp: Campaign, sample: Sample):
    """The validated ``Scenario`` of one sample (ConfigError names the axis)."""
    sc = scenario_mapping(camp, sample)
    try:
        return scenario_from_dict(sc, source=sc['name'])
    except ConfigError as exc:
        vals = ', '.join(f'{k}={v!r}' for k, v in sample.values.items())
        raise ConfigError(f'axes ({vals}): the scenario is invalid: {exc}') from None


def run_hash(scenario_map: dict, controller: Controller) -> str:
    """Hash (hex, 16 chars) of a run's full spec: the scenario mapping, the controller
    and the observer. ``--resume`` keys finished runs by it."""
    blob = json.dumps({'scenario': scenario_map, 'controller': controller.controller,
                       'observer': controller.observer}, sort_keys=True,
                      separators=(',', ':'))
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def expand(camp: Campaign) -> list:
    """One run spec (plain dict, picklable) per sample and controller; ``run`` =
    ``sample * len(controllers) + controller position``."""
    runs = []
    nc = len(camp.controllers)
    for s in samples(camp):
        sc = scenario_mapping(camp, s)
        for j, c in enumerate(camp.controllers):
            runs.append({'run': s.index * nc + j, 'sample': s.index, 'replicate': s.replicate,
                         'seed': s.seed, 'controller': c.controller, 'observer': c.observer,
                         'label': c.label, 'values': dict(s.values), 'scenario': sc,
                         'hash': run_hash(sc, c)})
    return runs
