"""The shipped, tuned gains: ``config/gains/<family>.yaml`` (docs/tuning.md).

Each controller family's gains come from, in order (a later one replaces a
key of an earlier one):

1. the built-in defaults (``controllers.laws.DEFAULT_GAINS``, the preset's
   ``PRESET_GAINS``, the derived ``w_c``/``kp``/``kv``/``ki``);
2. the family's gains file ``config/gains/<family>.yaml``, written by
   ``aftdo tune``, when the file exists, its ``preset`` is the scenario's and
   it was tuned with the run's state estimator (a file absent, or tuned for
   another preset or estimator: step 1 alone);
3. the scenario's ``gains: {<family>: {<loop>: {...}}}``.

A gains file also carries the tuned parameters of the family's own observer
(``observers: {<observer>: {...}}``). An observer's parameters come from the
file of the family it belongs to (``registry.DEFAULT_OBSERVER``: the AFTDO's
from ``aftdo.yaml``, the ESO's from ``adrc.yaml``) whichever law it serves, and
the scenario's ``observers:`` replaces them key by key. The format::

    family: aftdo                 # the file's family (the file name's stem when shipped)
    preset: realistic             # the vehicle preset it was tuned for
    observer: aftdo               # the observer it was tuned with ('none': no observer)
    gains:                        # per loop, keys of controllers.laws.gain_array
      position: {delta: 1.2, k: 4.1, sigma: 0.9}
      attitude: {delta: 5.3, k: 18.0, sigma: 2.2}
    observers:                    # per observer, constructor keywords (6 channels)
      aftdo: {L_min: [...], L0: [...]}
    provenance: {...}             # cost before and after, seeds, budget, optimiser, ...

Every error raises ConfigError naming the file and the key.
"""
from pathlib import Path
from typing import Optional, Tuple

import yaml

from aftdo_ros.core import paths, registry
from aftdo_ros.core.controllers.laws import gain_array
from aftdo_ros.core.errors import ConfigError
from aftdo_ros.core.observers import make_observer

#: Sub-folder of ``config/`` holding the gains files.
KIND = 'gains'

#: Top-level keys of a gains file.
FILE_KEYS = ('family', 'preset', 'observer', 'gains', 'observers', 'provenance')

LOOPS = ('position', 'attitude')

_CACHE: dict = {}


def gains_dir() -> Path:
    """The folder of the shipped gains files, ``config/gains``."""
    return paths.config_dir() / KIND


def _plain(value):
    """YAML-safe copy: tuples to lists, numpy scalars and arrays to floats and lists."""
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if hasattr(value, 'tolist'):
        return value.tolist()
    return value


def validate(data, where: str) -> dict:
    """Check a gains-file mapping; return ``{family, preset, observer, gains, observers,
    provenance}`` with every loop and observer section present (possibly empty).

    Parameters
    ----------
    data : dict
        The file's content.
    where : str
        Label of the file in the messages (its path).
    """
    if not isinstance(data, dict):
        raise ConfigError(f'{where}: must be a mapping with keys {", ".join(FILE_KEYS)}')
    for key in data:
        if key not in FILE_KEYS:
            raise ConfigError(f'{where}: unknown key {key!r} (known: {", ".join(FILE_KEYS)})')
    family = registry.check_controller(data.get('family'), f'{where}: family')
    preset = data.get('preset')
    if not isinstance(preset, str) or not preset:
        raise ConfigError(f'{where}: preset: required (the preset the gains were tuned for)')
    observer = registry.check_observer(data.get('observer'), family, f'{where}: observer')
    gains = data.get('gains') or {}
    if not isinstance(gains, dict):
        raise ConfigError(f'{where}: gains: must be a mapping of loops (position, attitude)')
    out_gains = {}
    for loop, values in gains.items():
        if loop not in LOOPS:
            raise ConfigError(f'{where}: gains.{loop}: unknown loop (position, attitude)')
        if not isinstance(values, dict):
            raise ConfigError(f'{where}: gains.{loop}: must be a mapping of gains')
        gain_array(loop, family, values, where=f'{where}: gains.{loop}', preset=preset)
        out_gains[loop] = dict(values)
    observers = data.get('observers') or {}
    if not isinstance(observers, dict):
        raise ConfigError(f'{where}: observers: must be a mapping of observers')
    for name, kw in observers.items():
        if name not in registry.OBSERVERS:
            raise ConfigError(f'{where}: observers.{name}: unknown observer (one of '
                              f'{", ".join(registry.OBSERVERS)})')
        if not isinstance(kw, dict):
            raise ConfigError(f'{where}: observers.{name}: must be a mapping')
        try:
            make_observer(name, dict(kw))
        except ConfigError as exc:
            raise ConfigError(f'{where}: observers.{name}: {exc}') from None
    provenance = data.get('provenance') or {}
    if not isinstance(provenance, dict):
        raise ConfigError(f'{where}: provenance: must be a mapping')
    return {'family': family, 'preset': preset, 'observer': observer, 'gains': out_gains,
            'observers': {k: dict(v) for k, v in observers.items()},
            'provenance': provenance}


def read(path) -> dict:
    """Read and validate the gains file at ``path`` (:func:`validate`); cached by the
    file's modification time, so a changed file is read again."""
    path = Path(path)
    try:
        stat = path.stat()
    except OSError as exc:
        raise ConfigError(f'gains file {path}: {exc.strerror or exc}') from None
    key = (str(path.resolve()), stat.st_mtime_ns, stat.st_size)
    if key not in _CACHE:
        try:
            data = yaml.safe_load(path.read_text())
        except yaml.YAMLError as exc:
            raise ConfigError(f'gains file {path}: invalid YAML: {exc}') from None
        _CACHE[key] = validate(data, f'gains file {path}')
    return _CACHE[key]


def write(path, content: dict, header: str = '') -> Path:
    """Validate ``content`` (:func:`validate`) and write it as YAML to ``path`` with the
    comment lines ``header`` on top; return the path."""
    content = _plain(content)
    validate(content, f'gains file {path}')
    text = ''.join(f'# {line}'.rstrip() + '\n' for line in header.splitlines())
    text += yaml.safe_dump(content, sort_keys=False, default_flow_style=None, width=95)
    path = Path(path)
    path.write_text(text)
    return path


def shipped(family: str, folder=None) -> Optional[dict]:
    """The gains file of ``family`` in ``folder`` (default :func:`gains_dir`), validated;
    None when there is none. A file whose ``family`` is not its name is an error."""
    registry.check_controller(family)
    folder = gains_dir() if folder is None else Path(folder)
    path = folder / f'{family}.yaml'
    if not path.is_file():
        return None
    data = read(path)
    if data['family'] != family:
        raise ConfigError(f'gains file {path}: family: {data["family"]!r} in the file of '
                          f'{family!r}')
    return dict(data, path=str(path))


def apply(preset: str, gains: dict, observers: dict, folder=None,
          estimator: Optional[str] = None) -> Tuple[dict, dict, dict]:
    """Layer the shipped files of ``folder`` under a scenario's ``gains`` and ``observers``.

    Parameters
    ----------
    preset : str
        The scenario's preset name; a file tuned for another preset is not applied.
    gains, observers : dict
        The scenario's sections (``{family: {loop: {key: value}}}``,
        ``{observer: {key: value}}``); their keys replace the files'.
    folder : path, optional
        Folder of the gains files (default :func:`gains_dir`).
    estimator : str, optional
        The run's state estimator; a file tuned with another one
        (``provenance.training.estimator``) is not applied.

    Returns
    -------
    (gains, observers, files)
        The layered sections (new dicts) and ``{family: path}`` of the files applied.
    """
    out_g = {fam: {loop: dict(v or {}) for loop, v in (g or {}).items()}
             for fam, g in (gains or {}).items()}
    out_o = {name: dict(v or {}) for name, v in (observers or {}).items()}
    files = {}
    for family in registry.CONTROLLERS:
        data = shipped(family, folder)
        if data is None or data['preset'] != preset:
            continue
        tuned_with = (data['provenance'].get('training') or {}).get('estimator')
        if estimator is not None and tuned_with is not None and tuned_with != estimator:
            continue
        files[family] = data['path']
        fam = out_g.setdefault(family, {})
        for loop, values in data['gains'].items():
            fam[loop] = {**values, **fam.get(loop, {})}
        own = registry.DEFAULT_OBSERVER[family]
        if own in data['observers'] and data['observer'] == own:
            out_o[own] = {**data['observers'][own], **out_o.get(own, {})}
    return out_g, out_o, files
