"""Shared helpers of the bench tables (``bench/*_table.py``).

A script imports it after putting its own folder on ``sys.path`` (``python
bench/x.py`` does that already, a test that loads the script by its path does
not)::

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from _tables import med, top  # noqa: E402
"""
from concurrent.futures import ProcessPoolExecutor
import statistics


def med(xs):
    """Median of the values of ``xs`` that are not None (None when there are none)."""
    xs = [x for x in xs if x is not None]
    return statistics.median(xs) if xs else None


def top(xs):
    """Largest of the values of ``xs`` that are not None (None when there are none)."""
    xs = [x for x in xs if x is not None]
    return max(xs) if xs else None


def seed_range(text: str) -> range:
    """The seeds of ``'first-last'`` (or a single ``'k'``), both ends included."""
    first, _, last = str(text).partition('-')
    return range(int(first), int(last or first) + 1)


def run_all(fn, jobs: list, workers: int) -> list:
    """``[fn(j) for j in jobs]`` in ``workers`` processes, in the order of ``jobs``."""
    with ProcessPoolExecutor(max(1, int(workers))) as ex:
        return list(ex.map(fn, jobs))


def fmt(v, digits: int = 2) -> str:
    """``v`` with ``digits`` decimals, ``'-'`` for None."""
    return '-' if v is None else f'{v:.{digits}f}'


def seeds_of(text: str) -> list:
    """``'1-10'`` or ``'1,3,5'`` -> list of ints."""
    out = []
    for part in text.split(','):
        a, _, b = part.partition('-')
        out.extend(range(int(a), int(b or a) + 1))
    return out


def merge(base: dict, extra: dict) -> dict:
    """Nested dict merge (``extra`` wins)."""
    out = dict(base or {})
    for k, v in (extra or {}).items():
        out[k] = merge(out.get(k), v) if isinstance(v, dict) else v
    return out
