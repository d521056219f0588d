"""Campaign summary: ``report.md`` with PNG figures beside it, from the result table.

- Summary per controller label: runs, survival rate (no loss of control, no
  error), median and 90th percentile overshoot, median recovery time and
  estimation error, runs that raised.
- Heatmaps over the two axes of ``report.heatmap`` (``heatmap_survival.png``,
  ``heatmap_overshoot.png``): one panel per controller; a grid axis gives
  one cell per value, a random axis ``report.bins`` equal-width bins.
- CDFs of the overshoot (runs that kept control) and of the recovery time (a
  run that never recovered keeps the curve below 1) per controller
  (``cdf.png``).
- The worst runs (``report.worst`` per controller: loss of control first,
  then the largest overshoot) with their seeds and the ``aftdo sim`` command
  that flies each again from its scenario file in ``scenarios/``.
"""
import math
from pathlib import Path

import numpy as np
import yaml

from aftdo_ros.analysis.plots import pyplot

SURVIVAL_NOTE = 'survival = no loss of control (simulator verdict) and no error'


def _ok(df):
    lost = df['loss_of_control'].fillna(True).astype(bool) if 'loss_of_control' in df else False
    err = df['error'].fillna('') != '' if 'error' in df else False
    return ~(lost | err)


def _fmt(v, digits=3):
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return 'n/a'
    if isinstance(v, float):
        return f'{v:.{digits}f}'
    return str(v)


def _col(df, name):
    if name not in df.columns:
        return np.full(len(df), np.nan)
    return df[name].astype(float).to_numpy()


def _bins(camp, df, name):
    """Cell edges / labels and the cell index of every row for one axis."""
    axis = next(a for a in camp.axes if a.name == name)
    vals = df[name].astype(float).to_numpy()
    if axis.kind == 'grid':
        levels = sorted(set(float(v) for v in axis.values))
        idx = np.array([levels.index(float(v)) for v in vals])
        return [f'{v:g}' for v in levels], idx
    lo, hi = float(np.nanmin(vals)), float(np.nanmax(vals))
    if axis.kind == 'random' and axis.dist in ('uniform', 'loguniform', 'randint'):
        lo, hi = float(axis.args[0]), float(axis.args[1])
    n = int(camp.report.get('bins') or 6)
    edges = np.linspace(lo, hi, n + 1)
    idx = np.clip(np.searchsorted(edges, vals, side='right') - 1, 0, n - 1)
    return [f'{edges[i]:.3g}-{edges[i + 1]:.3g}' for i in range(n)], idx


def heatmaps(camp, df, out: Path) -> list:
    """Survival and median-overshoot heatmaps over ``report.heatmap``; the PNG names."""
    plt = pyplot()
    ax_x, ax_y = camp.report['heatmap']
    xl, xi = _bins(camp, df, ax_x)
    yl, yi = _bins(camp, df, ax_y)
    labels = [c.label for c in camp.controllers]
    ok = _ok(df).to_numpy()
    over = _col(df, 'overshoot_pct')
    lab = df['label'].to_numpy()
    files = []
    for what, fname, cmap in (('survival rate', 'heatmap_survival.png', 'RdYlGn'),
                              ('median overshoot %', 'heatmap_overshoot.png', 'viridis')):
        fig, axes = plt.subplots(1, len(labels), figsize=(3.8 * len(labels) + 1.2, 3.8),
                                 squeeze=False, layout='constrained')
        grids = []
        for c in labels:
            g = np.full((len(yl), len(xl)), np.nan)
            for j in range(len(yl)):
                for i in range(len(xl)):
                    sel = (lab == c) & (xi == i) & (yi == j)
                    if not sel.any():
                        continue
                    if what == 'survival rate':
                        g[j, i] = ok[sel].mean()
                    else:
                        v = over[sel & ok]
                        v = v[np.isfinite(v)]
                        g[j, i] = np.median(v) if v.size else np.nan
            grids.append(g)
        finite = [g[np.isfinite(g)] for g in grids]
        vmax = 1.0 if what == 'survival rate' else max(
            [float(f.max()) for f in finite if f.size] + [1e-9])
        for ax, c, g in zip(axes[0], labels, grids):
            im = ax.imshow(g, origin='lower', aspect='auto', cmap=cmap, vmin=0.0, vmax=vmax)
            for j in range(len(yl)):
                for i in range(len(xl)):
                    if np.isfinite(g[j, i]):
                        ax.text(i, j, f'{g[j, i]:.2g}', ha='center', va='center', fontsize=7)
            ax.set_xticks(range(len(xl)), xl, rotation=45, fontsize=7)
            ax.set_yticks(range(len(yl)), yl, fontsize=7)
            ax.set_xlabel(ax_x)
            ax.set_ylabel(ax_y)
            ax.set_title(c)
        fig.colorbar(im, ax=axes[0].tolist(), label=what)
        fig.suptitle(f'{camp.name}: {what}')
        fig.savefig(out / fname, dpi=110)
        plt.close(fig)
        files.append(fname)
    return files


def cdfs(camp, df, out: Path) -> str:
    """CDFs of overshoot (runs that kept control) and recovery time per controller."""
    plt = pyplot()
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 3.8), layout='constrained')
    ok = _ok(df).to_numpy()
    for c in [c.label for c in camp.controllers]:
        sel = (df['label'] == c).to_numpy()
        if not sel.any():
            continue
        v = np.sort(_col(df, 'overshoot_pct')[sel & ok])
        v = v[np.isfinite(v)]
        if v.size:
            a1.step(v, np.arange(1, v.size + 1) / sel.sum(), where='post', label=c)
        r = _col(df, 'recovery_time_s')[sel]
        rf = np.sort(r[np.isfinite(r)])
        if rf.size:
            a2.step(rf, np.arange(1, rf.size + 1) / sel.sum(), where='post', label=c)
    a1.set_xlabel('overshoot (%)')
    a1.set_ylabel('fraction of runs')
    a1.set_title('overshoot (runs that kept control)')
    a2.set_xlabel('recovery time (s, 0.05 m band)')
    a2.set_title('recovery time (never recovered: curve stays below 1)')
    for a in (a1, a2):
        a.grid(alpha=0.3)
        a.set_ylim(0, 1.02)
        a.legend(fontsize=8)
    fig.suptitle(f'{camp.name}: CDFs')
    fig.savefig(out / 'cdf.png', dpi=110)
    plt.close(fig)
    return 'cdf.png'


def worst_runs(df, k: int):
    """The ``k`` worst rows per label (loss of control or error first, then overshoot)."""
    if not len(df) or k <= 0:
        return df.iloc[0:0]
    d = df.assign(_bad=~_ok(df), _m=_col(df, 'overshoot_pct'))
    d['_m'] = d['_m'].fillna(math.inf)
    parts = []
    for _, g in d.groupby('label', sort=False):
        parts.append(g.sort_values(['_bad', '_m', 'run'], ascending=[False, False, True])
                     .head(k))
    import pandas as pd   # the campaign extra: this module loads without it
    return pd.concat(parts).drop(columns=['_bad', '_m'])


def summary_rows(camp, df) -> list:
    """One summary dict per controller label."""
    out = []
    ok = _ok(df).to_numpy()
    for c in camp.controllers:
        sel = (df['label'] == c.label).to_numpy()
        n = int(sel.sum())
        over = _col(df, 'overshoot_pct')[sel & ok]
        over = over[np.isfinite(over)]
        rec = _col(df, 'recovery_time_s')[sel & ok]
        rec = rec[np.isfinite(rec)]
        est = _col(df, 'estimation_error_pct')[sel & ok]
        est = est[np.isfinite(est)]
        err = int((df['error'].fillna('') != '').to_numpy()[sel].sum()) if 'error' in df else 0
        out.append({'label': c.label, 'controller': c.controller, 'observer': c.observer,
                    'runs': n, 'survival': float(ok[sel].mean()) if n else None,
                    'overshoot_median': float(np.median(over)) if over.size else None,
                    'overshoot_p90': float(np.percentile(over, 90)) if over.size else None,
                    'recovery_median': float(np.median(rec)) if rec.size else None,
                    'recovered': int(rec.size),
                    'estimation_median': float(np.median(est)) if est.size else None,
                    'errors': err})
    return out


def write_scenario(out: Path, spec: dict) -> Path:
    """Write a run's scenario file (``scenarios/run<N>.yaml``) for replay."""
    folder = out / 'scenarios'
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"run{spec['run']:06d}.yaml"
    path.write_text(yaml.safe_dump(spec['scenario'], sort_keys=False))
    return path


def replay_command(path: Path, spec: dict) -> str:
    """The ``aftdo sim`` command that flies a run again."""
    return (f"aftdo sim {path} --controller {spec['controller']} "
            f"--observer {spec['observer']} --json")


def write_summary(camp, df, out: Path, runs_by_index: dict) -> Path:
    """Write ``report.md`` and its PNGs into ``out``; return the Markdown path."""
    out = Path(out)
    lines = [f'# Campaign {camp.name}', '']
    if camp.description:
        lines += [camp.description, '']
    axes_txt = ', '.join(f'`{a.name}` = {a.text}' for a in camp.axes) or 'none'
    lines += [f'Base scenario `{camp.scenario}`, campaign seed {camp.seed}, {camp.seeds} '
              f'sample(s) per grid point, {camp.n_samples} samples x '
              f'{len(camp.controllers)} controllers = {camp.n_runs} runs '
              f'({len(df)} in the table).', '', f'Axes: {axes_txt}.', '',
              '## Summary', '', f'({SURVIVAL_NOTE}; medians over the runs that kept control; '
              'recovery over the runs that recovered)', '',
              '| controller | observer | runs | survival | overshoot median % | '
              'overshoot p90 % | recovery median s (recovered) | estimation error median % '
              '| errors |', '|---|---|---|---|---|---|---|---|---|']
    for s in summary_rows(camp, df):
        surv = 'n/a' if s['survival'] is None else f"{100 * s['survival']:.1f} %"
        lines.append(f"| {s['label']} | {s['observer']} | {s['runs']} | {surv} | "
                     f"{_fmt(s['overshoot_median'])} | {_fmt(s['overshoot_p90'])} | "
                     f"{_fmt(s['recovery_median'], 2)} ({s['recovered']}) | "
                     f"{_fmt(s['estimation_median'])} | {s['errors']} |")
    lines.append('')
    if len(df) and camp.report.get('heatmap'):
        files = heatmaps(camp, df, out)
        ax_x, ax_y = camp.report['heatmap']
        lines += [f'## Heatmaps over {ax_x} x {ax_y}', '']
        lines += [f'![{f}]({f})' for f in files] + ['']
    if len(df):
        lines += ['## CDFs', '', f'![cdf]({cdfs(camp, df, out)})', '']
    k = int(camp.report.get('worst') or 0)
    worst = worst_runs(df, k)
    if len(worst):
        lines += [f'## Worst runs ({k} per controller)', '',
                  'Each scenario file holds the run (axes applied, seed set); the command '
                  'flies it again bit for bit.', '',
                  '| run | controller | seed | ' + ' | '.join(camp.axis_names)
                  + ' | overshoot % | recovery s | loss of control | replay |',
                  '|---|---|---|' + '---|' * len(camp.axis_names) + '---|---|---|---|']
        for _, r in worst.iterrows():
            spec = runs_by_index[int(r['run'])]
            path = write_scenario(out, spec)
            loc = 'no'
            if r.get('error'):
                loc = f"error: {r['error']}"
            elif bool(r.get('loss_of_control')):
                loc = (f"{r.get('loss_of_control_reason')} at "
                       f"{_fmt(r.get('loss_of_control_time_s'))} s")
            vals = ' | '.join(_fmt(r[a]) if isinstance(r[a], float) else str(r[a])
                              for a in camp.axis_names)
            lines.append(f"| {int(r['run'])} | {r['label']} | {int(r['seed'])} | {vals} | "
                         f"{_fmt(r.get('overshoot_pct'))} | {_fmt(r.get('recovery_time_s'), 2)}"
                         f" | {loc} | `{replay_command(path.relative_to(out), spec)}` |")
        lines += ['', 'Replay commands are relative to the campaign folder.', '']
    path = out / 'report.md'
    path.write_text('\n'.join(lines) + '\n')
    return path
