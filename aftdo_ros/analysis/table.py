"""The per-tick run table: one row per control tick, the columns the analysis works on.

:func:`run_table` flattens a :class:`aftdo_ros.core.run.RunData` (what
every metric and figure uses) into named 1-D columns: ``t`` (s), then each
array of the run, one column per component, named ``<field>_<component>``:

    pos_true_x/y/z, vel_true_x/y/z (m, m/s, world ENU), euler_true_roll/pitch/yaw (rad),
    pos_meas_x/y/z, euler_meas_roll/pitch/yaw, pos_ref_x/y/z,
    d_true_x/y/z/phi/theta/psi (m/s^2 world, rad/s^2 Euler), d_hat_... (NaN: no estimate),
    motor_cmd_1..4, rotor_speed_1..4 (rad/s), and when recorded yaw_ref (rad),
    euler_des_roll/pitch/yaw, thrust_sp (N), motor_applied_1..4 (rad/s), wind_x/y/z (m/s),
    effectiveness_1..4, and the full true state state_x/y/z, state_vx/vy/vz,
    state_qx/qy/qz/qw, state_p/q/r (rad/s, body), state_omega1..4 (rad/s),

and ``faults``: the ids and kinds of the faults active at the tick (wind
excluded), ``;``-separated. :func:`write_csv` and :func:`write_parquet` write
it (``aftdo bag export``); the parquet file also carries the ``run/info`` JSON
as schema metadata (``aftdo.run_info``).
"""
import csv
import json
from typing import Dict, List, Tuple

import numpy as np

from aftdo_ros.core.run import WIND_KINDS

COMPONENTS = {3: ('x', 'y', 'z'), 4: ('1', '2', '3', '4'),
              6: ('x', 'y', 'z', 'phi', 'theta', 'psi'),
              17: ('x', 'y', 'z', 'vx', 'vy', 'vz', 'qx', 'qy', 'qz', 'qw', 'p', 'q', 'r',
                   'omega1', 'omega2', 'omega3', 'omega4')}
EULER = ('roll', 'pitch', 'yaw')
# (field, columns) in table order; optional fields only when the run has them.
FIELDS = (('pos_true', 3), ('vel_true', 3), ('euler_true', 3), ('pos_meas', 3),
          ('euler_meas', 3), ('pos_ref', 3), ('d_true', 6), ('d_hat', 6), ('motor_cmd', 4),
          ('rotor_speed', 4), ('yaw_ref', 1), ('euler_des', 3), ('thrust_sp', 1),
          ('motor_applied', 4), ('wind', 3), ('effectiveness', 4), ('state', 17))


def _active_faults(run) -> List[str]:
    """The non-wind faults active at each tick, from the ``fault/active`` events."""
    out = [''] * run.n
    events = sorted(run.fault_events, key=lambda e: float(e.get('t', 0.0)))
    for i, ev in enumerate(events):
        t0 = float(ev.get('t', 0.0))
        t1 = float(events[i + 1].get('t', 0.0)) if i + 1 < len(events) else np.inf
        names = ';'.join(f"{f.get('id', '?')}:{f.get('kind', '?')}"
                         for f in ev.get('faults', []) if f.get('kind') not in WIND_KINDS)
        k0 = int(np.searchsorted(run.t, t0 - 1e-12))
        k1 = int(np.searchsorted(run.t, t1 - 1e-12))
        for k in range(k0, min(k1, run.n)):
            out[k] = names
    return out


def run_table(run) -> Tuple[List[str], Dict[str, np.ndarray]]:
    """Return ``(column names, {name: column})`` of the per-tick table of ``run``.

    Parameters
    ----------
    run : RunData
        A loaded run (:func:`aftdo_ros.analysis.rundata.load_run`).

    Returns
    -------
    names : list of str
        Column names in table order (module docstring).
    columns : dict
        Float64 arrays of length ``run.n``; ``faults`` is an object array of str.
    """
    cols: Dict[str, np.ndarray] = {'t': np.asarray(run.t, dtype=np.float64)}
    for name, width in FIELDS:
        value = getattr(run, name, None)
        if value is None:
            continue
        arr = np.asarray(value, dtype=np.float64)
        if width == 1:
            cols[name] = arr.reshape(-1)
            continue
        comps = EULER if name.startswith('euler') else COMPONENTS[width]
        for j, comp in enumerate(comps):
            cols[f'{name}_{comp}'] = arr[:, j]
    cols['faults'] = np.array(_active_faults(run), dtype=object)
    return list(cols), cols


def write_csv(run, path) -> int:
    """Write the table of ``run`` as CSV (floats with 17 significant digits); return rows."""
    names, cols = run_table(run)
    with open(path, 'w', newline='') as fh:
        w = csv.writer(fh)
        w.writerow(names)
        data = [cols[n] for n in names]
        for k in range(run.n):
            w.writerow([c[k] if n == 'faults' else format(float(c[k]), '.17g')
                        for n, c in zip(names, data)])
    return run.n


def write_parquet(run, path) -> int:
    """Write the table of ``run`` as Parquet (pyarrow), ``run/info`` in its metadata; rows."""
    try:
        import pyarrow.parquet   # optional: only Parquet export needs it
    except ImportError as exc:  # pragma: no cover - pyarrow: extra `parquet`, requirements.txt
        raise ValueError('format parquet: pyarrow is not installed (pip install pyarrow)'
                         ) from exc
    names, cols = run_table(run)
    pa = pyarrow
    arrays = [pa.array(cols[n].tolist(), type=pa.string()) if n == 'faults'
              else pa.array(cols[n], type=pa.float64()) for n in names]
    table = pa.Table.from_arrays(arrays, names=names)
    meta = {b'aftdo.run_info': json.dumps(run.info, default=str).encode('utf-8'),
            b'aftdo.source': str(run.source).encode('utf-8')}
    table = table.replace_schema_metadata(meta)
    pyarrow.parquet.write_table(table, path)
    return run.n
