"""Survival boundary of a complete motor loss from the motor_loss_margin campaign.

``python bench/motor_loss_margin_figure.py DIR [--out docs/figures/motor_loss_margin.png]``:
reads ``DIR/runs.jsonl`` of ``aftdo campaign motor_loss_margin --out DIR``
(config/campaigns/motor_loss_margin.yaml), draws one panel per wind speed with the
thrust margin ``4 F_max / (m g)`` (``F_max = k_f omega_max^2``, the true preset) on x
and the lost motor on y, each grid point kept in every one of its samples (o), in some
(the fraction written next to it) or in none (x) (kept: loss_of_control false), and
prints per motor and wind the fraction kept at each ``omega_max`` and the smallest
``omega_max`` from which every larger one of the sweep kept every sample (the
boundary; ``-`` when the largest does not).
"""
import argparse
import json
import sys
from pathlib import Path


def load_rows(folder: Path) -> list:
    """The campaign's rows (``runs.jsonl``), errors left out."""
    rows = []
    with open(folder / 'runs.jsonl') as fh:
        for line in fh:
            if line.strip():
                r = json.loads(line)
                if not r.get('error'):
                    rows.append(r)
    return rows


def margin(omega_max: float, preset: str = 'realistic') -> float:
    """Thrust margin ``4 k_f omega_max^2 / (m g)`` of ``preset`` at ``omega_max`` rad/s."""
    from aftdo_ros.core.plant.params import load_preset
    p = load_preset(preset)
    return 4.0 * p.k_f * omega_max ** 2 / (p.mass * p.gravity)


def kept(rows, motor: int, wind: float) -> dict:
    """``{omega_max: (kept, runs)}`` of the samples of ``motor`` and ``wind``."""
    out = {}
    for r in rows:
        if int(r['motor']) == motor and abs(float(r['wind_speed']) - wind) < 1e-9:
            k, n = out.get(float(r['omega_max']), (0, 0))
            out[float(r['omega_max'])] = (k + (not r['loss_of_control']), n + 1)
    return out


def boundary(rows, motor: int, wind: float):
    """Smallest ``omega_max`` of the sweep from which every larger one kept control in
    every sample (None: the largest lost control in some)."""
    best = None
    for w, (k, n) in sorted(kept(rows, motor, wind).items(), reverse=True):
        if k < n:
            break
        best = w
    return best


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('folder', help='the campaign --out folder')
    p.add_argument('--out', default='docs/figures/motor_loss_margin.png')
    a = p.parse_args(argv)
    rows = load_rows(Path(a.folder))
    winds = sorted({float(r['wind_speed']) for r in rows})
    motors = sorted({int(r['motor']) for r in rows})
    from aftdo_ros.analysis.plots import pyplot
    plt = pyplot()
    fig, axes = plt.subplots(1, len(winds), figsize=(4.2 * len(winds), 3.2), sharey=True,
                             squeeze=False)
    oms = sorted({float(r['omega_max']) for r in rows})
    print('| wind (m/s) | motor | ' + ' | '.join(f'{w:g}' for w in oms)
          + ' | boundary (rad/s, margin) |')
    print('| --- | --- | ' + ' | '.join('---' for _ in oms) + ' | --- |')
    for ax, wind in zip(axes[0], winds):
        for mot in motors:
            pts = kept(rows, mot, wind)
            for w, (k, n) in sorted(pts.items()):
                x = margin(w)
                mk, col = (('o', 'tab:green') if k == n else ('x', 'tab:red') if k == 0
                           else ('s', 'tab:orange'))
                ax.plot(x, mot, mk, color=col, ms=8, fillstyle='none' if mk == 's' else 'full')
                if 0 < k < n:
                    ax.annotate(f'{k}/{n}', (x, mot), xytext=(0, 7),
                                textcoords='offset points', ha='center', fontsize=7)
            b = boundary(rows, mot, wind)
            if b is not None:
                ax.plot([margin(b)] * 2, [mot - 0.35, mot + 0.35], color='k', lw=1.5)
            cells = ' | '.join(f'{pts[w][0]}/{pts[w][1]}' if w in pts else '' for w in oms)
            print(f'| {wind:g} | {mot} | {cells} | '
                  f'{"-" if b is None else f"{b:g}, {margin(b):.2f}"} |')
        ax.axvline(margin(948.0), color='0.6', ls='--', lw=1)
        ax.set_title(f'constant wind {wind:g} m/s')
        ax.set_xlabel('thrust margin 4 F_max / (m g)')
        ax.set_yticks(motors)
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel('lost motor')
    fig.suptitle('Complete motor loss, AFTDO-FTC: every sample kept (o), some (square, '
                 'k/n), none (x); bar = boundary, dashed = preset', fontsize=9)
    fig.tight_layout()
    Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(a.out, dpi=110)
    print(f'wrote {a.out}', file=sys.stderr)
    return 0


if __name__ == '__main__':
    sys.exit(main())
