"""Where the package's data files (presets, scenarios, node parameters) live."""
from pathlib import Path
import sys
from typing import Any, Optional, Tuple

import yaml

from aftdo_ros.core.errors import ConfigError

PACKAGE = 'aftdo_ros'


def config_dir() -> Path:
    """Return the ``config/`` folder of this package.

    Looks, in order, at the source tree (editable installs and checkouts), the
    interpreter prefix (``pip install``), and the ament index (colcon install).
    """
    here = Path(__file__).resolve()
    candidates = [here.parents[2] / 'config',
                  Path(sys.prefix) / 'share' / PACKAGE / 'config']
    # colcon install: <prefix>/lib/pythonX.Y/site-packages/aftdo_ros/core/paths.py
    candidates += [p / 'share' / PACKAGE / 'config' for p in here.parents[2:7]]
    try:
        # lazy: the ament index exists only in a ROS install (the core runs without)
        from ament_index_python.packages import get_package_share_directory
        candidates.append(Path(get_package_share_directory(PACKAGE)) / 'config')
    except Exception:  # noqa: BLE001 - ament index absent or package not indexed
        pass
    for path in candidates:
        if (path / 'presets').is_dir():
            return path
    raise FileNotFoundError(
        'aftdo_ros config/ folder not found; looked in: '
        + ', '.join(str(p) for p in candidates))


def resolve(kind: str, name_or_path: str, suffix: str = '.yaml') -> Path:
    """Resolve a preset/scenario given as a name (``paper_b``) or a file path.

    Parameters
    ----------
    kind : str
        Sub-folder of ``config/``: ``'presets'``, ``'scenarios'`` or ``'nodes'``.
    name_or_path : str
        A path to an existing file, or a bare name looked up in that folder.
    """
    path = Path(name_or_path)
    if path.is_file():
        return path
    folder = config_dir() / kind
    candidate = folder / (name_or_path if name_or_path.endswith(suffix)
                          else name_or_path + suffix)
    if candidate.is_file():
        return candidate
    known = sorted(p.stem for p in folder.glob('*' + suffix))
    raise FileNotFoundError(
        f'{kind[:-1]} {name_or_path!r} not found (not a file, and not one of: '
        f'{", ".join(known) or "none"})')


def load_yaml(kind: str, name_or_path: str, label: Optional[str] = None) -> Tuple[Any, Path]:
    """Read a YAML file of ``config/<kind>`` given by name or path: ``(data, path)``.

    Raises
    ------
    ConfigError
        ``'<label>: ... not found ...'`` or ``'<label> <stem>: invalid YAML: ...'``
        (``label`` defaults to the singular of ``kind``: ``'scenario'``).
    """
    label = label or kind[:-1]
    try:
        path = resolve(kind, str(name_or_path))
    except FileNotFoundError as exc:
        raise ConfigError(f'{label}: {exc}') from None
    try:
        data = yaml.safe_load(Path(path).read_text())
    except yaml.YAMLError as exc:
        raise ConfigError(f'{label} {path.stem!r}: invalid YAML: {exc}') from None
    return data, Path(path)
