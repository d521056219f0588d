"""Survival boundary of a complete motor loss from the motor_loss_margin campaign.

``python bench/motor_loss_margin_figure.py DIR [--out docs/figures/motor_loss_margin.png]``:
reads ``DIR/runs.jsonl`` of ``aftdo campaign motor_loss_margin --out DIR``
(config/campaigns/motor_loss_margin.yaml), draws one panel per wind speed with the
thrust margin ``4 F_max / (m g)`` (``F_max = k_f omega_max^2``, the true preset) on x
and the lost motor on y, a run kept (loss_of_control false) or lost, and prints per
motor and wind the smallest margin from which every larger one in the sweep survives
(the boundary; ``-`` when the largest does not).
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


def boundary(rows, motor: int, wind: float):
    """Smallest ``omega_max`` of the sweep from which every larger one kept control
    (None: the largest lost control)."""
    pts = sorted((float(r['omega_max']), not r['loss_of_control']) for r in rows
                 if int(r['motor']) == motor and abs(float(r['wind_speed']) - wind) < 1e-9)
    best = None
    for w, ok in reversed(pts):
        if not ok:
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
    print('| wind (m/s) | motor | smallest omega_max kept (rad/s) | thrust margin |')
    print('| --- | --- | --- | --- |')
    for ax, wind in zip(axes[0], winds):
        for mot in motors:
            pts = [r for r in rows if int(r['motor']) == mot
                   and abs(float(r['wind_speed']) - wind) < 1e-9]
            for r in pts:
                ok = not r['loss_of_control']
                ax.plot(margin(float(r['omega_max'])), mot, 'o' if ok else 'x',
                        color='tab:green' if ok else 'tab:red', ms=8)
            b = boundary(rows, mot, wind)
            if b is not None:
                ax.plot([margin(b)] * 2, [mot - 0.35, mot + 0.35], color='k', lw=1.5)
            print(f'| {wind:g} | {mot} | {"-" if b is None else f"{b:g}"} | '
                  f'{"-" if b is None else f"{margin(b):.2f}"} |')
        ax.axvline(margin(948.0), color='0.6', ls='--', lw=1)
        ax.set_title(f'constant wind {wind:g} m/s')
        ax.set_xlabel('thrust margin 4 F_max / (m g)')
        ax.set_yticks(motors)
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel('lost motor')
    fig.suptitle('Complete motor loss, AFTDO-FTC: kept (o) / lost (x); '
                 'bar = boundary, dashed = preset', fontsize=9)
    fig.tight_layout()
    Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(a.out, dpi=110)
    print(f'wrote {a.out}', file=sys.stderr)
    return 0


if __name__ == '__main__':
    sys.exit(main())
