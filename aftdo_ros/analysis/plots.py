"""Figures like the paper's Figs. 5-16, one line per run (controller), fault time marked.

Every function takes a list of :class:`~aftdo_ros.analysis.rundata.RunData`,
writes one PNG (matplotlib, Agg backend, no display needed) and returns its
path. :func:`make_figures` writes them all.

- ``disturbance.png``: estimate vs truth, a panel per faulted channel and run (Figs. 5-8)
- ``position.png``: x, y, z and their references (Figs. 9-10)
- ``altitude.png``: altitude error around the fault with the 0.05/0.1 m bands
- ``attitude.png``: roll, pitch, yaw and the desired attitude (Figs. 11-13)
- ``errors.png``: attitude errors (true - desired) and position errors (Figs. 14-15)
- ``motors.png``: rotor speeds (solid) and nominal commands (dotted) (Fig. 16)
- ``effectiveness.png`` (runs with an estimator): per-motor thrust effectiveness
  from d_hat, isolation decisions marked
- ``motor_loss.png`` (runs with a reduced-attitude switch): altitude and
  horizontal error, primary-axis (rotation-axis) tilt from vertical, spin rate
"""
from __future__ import annotations

from pathlib import Path
from typing import Optional, Sequence

import numpy as np

from aftdo_ros.core.metrics import CHANNELS, loss_of_control, omega_limits, saturation_limit
from aftdo_ros.core.rotation import quat_to_rot
from aftdo_ros.core.run import RunData

__all__ = ['make_figures', 'disturbance_figure', 'plot_disturbance', 'plot_position',
           'plot_altitude', 'plot_attitude', 'plot_errors', 'plot_motors', 'plot_effectiveness',
           'plot_motor_loss', 'run_labels']

_UNITS = ('m/s$^2$',) * 3 + ('rad/s$^2$',) * 3
_DPI = 110


def pyplot():
    """``matplotlib.pyplot`` on the Agg backend, imported where a figure is made."""
    import matplotlib   # matplotlib costs seconds: only figure makers pay it
    matplotlib.use('Agg', force=False)
    import matplotlib.pyplot as plt   # after use("Agg"), as above
    return plt


def run_labels(runs: Sequence[RunData]) -> list:
    """Legend labels: the controller of each run, made unique with a counter."""
    labels = [r.label for r in runs]
    out = []
    for i, lab in enumerate(labels):
        if labels.count(lab) > 1:
            lab = f'{lab} #{labels[:i + 1].count(lab)}'
        out.append(lab)
    return out


def _colors(n: int) -> list:
    cycle = ['C0', 'C3', 'C2', 'C1', 'C4', 'C5', 'C6', 'C7', 'C8', 'C9']
    return [cycle[i % len(cycle)] for i in range(n)]


def _mark_faults(axes, runs: Sequence[RunData]) -> None:
    """Fault time (black dashed) and each run's loss of control (its colour, dash-dot)."""

    times = sorted({r.fault_time for r in runs if r.fault_time is not None})
    losses = []
    for run, lab, col in zip(runs, run_labels(runs), _colors(len(runs))):
        lost, t_loc, _ = loss_of_control(run, limits=omega_limits(run.info),
                                         saturation_limit_s=saturation_limit(run.info))
        if lost:
            losses.append((t_loc, lab, col))
    for ax in np.ravel(axes):
        for i, tf in enumerate(times):
            ax.axvline(tf, color='k', lw=0.8, ls='--',
                       label='fault' if i == 0 else None)
        for t_loc, lab, col in losses:
            ax.axvline(t_loc, color=col, lw=0.9, ls='-.', label=f'{lab} loss of control')


def _finish(fig, axes, runs, path: Path, title: str) -> Path:
    _mark_faults(axes, runs)
    axes = np.ravel(axes)
    for ax in axes:
        ax.grid(True, lw=0.3)
    axes[0].legend(loc='best', fontsize=7)
    for ax in axes:
        if ax.get_subplotspec().is_last_row():
            ax.set_xlabel('t [s]')
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=_DPI)
    pyplot().close(fig)
    return path


def _channels(runs: Sequence[RunData], metrics: Optional[Sequence[dict]]) -> list:
    chans = []
    for m in metrics or []:
        for c in m.get('estimation_channels') or []:
            if c not in chans:
                chans.append(c)
    if chans:
        return [CHANNELS.index(c) for c in CHANNELS if c in chans]
    # No fault or no estimate: the channels where the truth moves the most.
    spread = np.max([np.std(r.d_true, axis=0) for r in runs], axis=0)
    top = float(np.max(spread))
    return [int(c) for c in np.flatnonzero(spread >= 0.1 * top)] if top > 0 else [2]


def disturbance_figure(runs: Sequence[RunData], metrics: Optional[Sequence[dict]] = None,
                       zoom: tuple = (-1.0, 5.0)):
    """The figure of :func:`plot_disturbance` (matplotlib Figure, not saved).

    One row per faulted channel, one column per run (controller), so that no
    run's estimate covers another's. In each panel the estimate is drawn first
    (the run's colour, translucent) and the truth on top of it (thin black; the
    fault time is the dashed line), so a noisy estimate cannot hide the truth.
    With a fault the panels show ``[t_f + zoom[0], t_f + zoom[1]]`` s around the
    first fault, y scaled per panel to the truth and the 1-99 % range of the
    estimate; without one, the whole run.
    """
    plt = pyplot()
    runs = list(runs)
    chans = _channels(runs, metrics)
    faults = [r.fault_time for r in runs if r.fault_time is not None]
    tf = min(faults) if faults else None
    ncol = len(runs)
    size = (1.0 + 3.4 * ncol, 2.1 * len(chans) + 0.9)
    fig, axes = plt.subplots(len(chans), ncol, figsize=size, sharex=True, squeeze=False)
    labels = run_labels(runs)
    for col, (run, lab, colour) in enumerate(zip(runs, labels, _colors(len(runs)))):
        sel = np.ones(run.n, dtype=bool)
        if tf is not None:
            sel = (run.t >= tf + zoom[0]) & (run.t <= tf + zoom[1])
        for row, c in enumerate(chans):
            ax = axes[row, col]
            vals = [run.d_true[sel, c]]
            if run.d_hat is not None:
                ax.plot(run.t, run.d_hat[:, c], color=colour, lw=0.7, alpha=0.75,
                        label='estimate', zorder=2)
                est = run.d_hat[sel, c]
                est = est[np.isfinite(est)]
                if est.size:
                    vals.append(np.percentile(est, [1.0, 99.0]))
            else:
                ax.text(0.5, 0.9, 'no estimator', transform=ax.transAxes, ha='center',
                        fontsize=7, color='0.4')
            ax.plot(run.t, run.d_true[:, c], color='k', lw=0.8, label='truth', zorder=3)
            v = np.concatenate(vals)
            v = v[np.isfinite(v)]
            if v.size:
                pad = 0.1 * (float(v.max() - v.min()) or 1.0)
                ax.set_ylim(float(v.min()) - pad, float(v.max()) + pad)
            if col == 0:
                ax.set_ylabel(f'd_{CHANNELS[c]} [{_UNITS[c]}]')
        axes[0, col].set_title(lab, fontsize=9, color=colour)
    if tf is not None:
        axes[0, 0].set_xlim(tf + zoom[0], tf + zoom[1])
    return fig, axes, tf


def plot_disturbance(runs: Sequence[RunData], path: 'str | Path',
                     metrics: Optional[Sequence[dict]] = None,
                     zoom: tuple = (-1.0, 5.0)) -> Path:
    """Disturbance estimate (colour) vs truth (black), one panel per faulted channel and
    run (:func:`disturbance_figure`)."""
    fig, axes, tf = disturbance_figure(runs, metrics, zoom)
    title = 'Lumped disturbance: estimate vs truth, one column per run'
    if tf is not None:
        title += f' (around the fault, t_f = {tf:g} s)'
    return _finish(fig, axes, runs, Path(path), title)


def plot_position(runs: Sequence[RunData], path: 'str | Path') -> Path:
    """Position x, y, z (true) and the reference."""
    plt = pyplot()
    fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    for run, lab, col in zip(runs, run_labels(runs), _colors(len(runs))):
        for i, ax in enumerate(axes):
            ax.plot(run.t, run.pos_true[:, i], color=col, lw=1.0, label=lab)
    ref = runs[0]
    for i, ax in enumerate(axes):
        ax.plot(ref.t, ref.pos_ref[:, i], color='k', lw=0.8, ls=':', label='reference')
        ax.set_ylabel(f'{"xyz"[i]} [m]')
    return _finish(fig, axes, runs, Path(path), 'Position (world, ENU)')


def plot_altitude(runs: Sequence[RunData], path: 'str | Path') -> Path:
    """Altitude error z - z_ref with the 0.05 m and 0.1 m recovery bands."""
    plt = pyplot()
    fig, axes = plt.subplots(1, 1, figsize=(8, 3.6), squeeze=False)
    ax = axes[0, 0]
    for run, lab, col in zip(runs, run_labels(runs), _colors(len(runs))):
        ax.plot(run.t, run.pos_true[:, 2] - run.pos_ref[:, 2], color=col, lw=1.0, label=lab)
    for band, ls in ((0.05, '-'), (0.1, ':')):
        ax.axhspan(-band, band, color='0.5', alpha=0.12, lw=0)
        ax.axhline(band, color='0.4', lw=0.6, ls=ls)
        ax.axhline(-band, color='0.4', lw=0.6, ls=ls)
    ax.set_ylabel('z - z_ref [m]')
    return _finish(fig, axes, runs, Path(path),
                   'Altitude error (bands: 0.05 m solid, 0.1 m dotted)')


def plot_attitude(runs: Sequence[RunData], path: 'str | Path') -> Path:
    """Roll, pitch, yaw (deg), true (solid) and desired (dotted)."""
    plt = pyplot()
    fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    names = ('roll', 'pitch', 'yaw')
    for run, lab, col in zip(runs, run_labels(runs), _colors(len(runs))):
        for i, ax in enumerate(axes):
            ax.plot(run.t, np.degrees(run.euler_true[:, i]), color=col, lw=1.0, label=lab)
            if run.euler_des is not None:
                ax.plot(run.t, np.degrees(run.euler_des[:, i]), color=col, lw=0.7, ls=':',
                        label=f'{lab} desired')
    for i, ax in enumerate(axes):
        ax.set_ylabel(f'{names[i]} [deg]')
    return _finish(fig, axes, runs, Path(path), 'Attitude (ZYX Euler)')


def _wrap(a: np.ndarray) -> np.ndarray:
    return (a + np.pi) % (2 * np.pi) - np.pi


def plot_errors(runs: Sequence[RunData], path: 'str | Path') -> Path:
    """Attitude errors (true - desired, deg) and position errors (true - reference, m)."""
    plt = pyplot()
    fig, axes = plt.subplots(3, 2, figsize=(11, 7), sharex=True)
    names = ('roll', 'pitch', 'yaw')
    for run, lab, col in zip(runs, run_labels(runs), _colors(len(runs))):
        if run.euler_des is not None:
            att = run.euler_des
        else:
            att = np.zeros_like(run.euler_true)
            if run.yaw_ref is not None:
                att[:, 2] = run.yaw_ref
        err = np.degrees(_wrap(run.euler_true - att))
        for i in range(3):
            axes[i, 0].plot(run.t, err[:, i], color=col, lw=1.0, label=lab)
            axes[i, 1].plot(run.t, run.pos_true[:, i] - run.pos_ref[:, i], color=col,
                            lw=1.0, label=lab)
    for i in range(3):
        axes[i, 0].set_ylabel(f'e_{names[i]} [deg]')
        axes[i, 1].set_ylabel(f'e_{"xyz"[i]} [m]')
    return _finish(fig, axes, runs, Path(path), 'Attitude errors (left) and position errors '
                   '(right)')


def plot_motors(runs: Sequence[RunData], path: 'str | Path') -> Path:
    """Rotor speeds (solid) and nominal commands (dotted) per motor, rad/s."""
    plt = pyplot()
    fig, axes = plt.subplots(2, 2, figsize=(11, 6), sharex=True)
    axes_f = axes.ravel()
    for run, lab, col in zip(runs, run_labels(runs), _colors(len(runs))):
        for i, ax in enumerate(axes_f):
            ax.plot(run.t, run.rotor_speed[:, i], color=col, lw=1.0, label=lab)
            ax.plot(run.t, run.motor_cmd[:, i], color=col, lw=0.6, ls=':',
                    label=f'{lab} command')
    for i, ax in enumerate(axes_f):
        ax.set_ylabel(f'motor {i + 1} [rad/s]')
    return _finish(fig, axes, runs, Path(path), 'Rotor speeds (solid) and commands (dotted)')


def plot_effectiveness(runs: Sequence[RunData], path: 'str | Path') -> Path:
    """Per-motor thrust effectiveness estimate (1 healthy, 0 lost); isolations marked."""
    plt = pyplot()
    fig, axes = plt.subplots(2, 2, figsize=(11, 6), sharex=True)
    axes_f = axes.ravel()
    for run, lab, col in zip(runs, run_labels(runs), _colors(len(runs))):
        if run.effectiveness is None:
            continue
        for i, ax in enumerate(axes_f):
            ax.plot(run.t, run.effectiveness[:, i], color=col, lw=1.0, label=lab)
        for ev in run.isolation_events:
            for m in ev.get('motors', [ev.get('motor')]):
                axes_f[int(m) - 1].axvline(float(ev['t_detect']), color=col, lw=0.8, ls=':')
        for ev in run.mode_events:
            for ax in axes_f:
                ax.axvspan(float(ev['t']), float(run.t[-1]), color=col, alpha=0.06)
    for i, ax in enumerate(axes_f):
        ax.set_ylabel(f'motor {i + 1} thrust eff. [-]')
        ax.set_ylim(-0.5, 1.5)
    return _finish(fig, axes, runs, Path(path),
                   'Motor effectiveness from d_hat (dotted: isolation; shaded: reduced-attitude '
                   'mode, estimates not valid)')


def _rotation_axis_tilt_deg(run: RunData) -> np.ndarray:
    """Angle (deg) of the body rotation axis ``R w`` from world z (NaN below 1 rad/s)."""
    q, w = run.state[:, 6:10], run.state[:, 10:13]
    out = np.full(run.n, np.nan)
    for k in range(run.n):
        ww = quat_to_rot(q[k]) @ w[k]
        nw = float(np.linalg.norm(ww))
        if nw > 1.0:
            out[k] = np.degrees(np.arccos(np.clip(abs(ww[2]) / nw, -1.0, 1.0)))
    return out


def plot_motor_loss(runs: Sequence[RunData], path: 'str | Path') -> Path:
    """Altitude error, horizontal error, rotation-axis tilt and spin rate (body z rate)."""
    plt = pyplot()
    fig, axes = plt.subplots(4, 1, figsize=(8, 9), sharex=True)
    for run, lab, col in zip(runs, run_labels(runs), _colors(len(runs))):
        err = run.pos_true - run.pos_ref
        axes[0].plot(run.t, err[:, 2], color=col, lw=1.0, label=lab)
        axes[1].plot(run.t, np.hypot(err[:, 0], err[:, 1]), color=col, lw=1.0, label=lab)
        if run.state is not None:
            axes[2].plot(run.t, _rotation_axis_tilt_deg(run), color=col, lw=1.0, label=lab)
            axes[3].plot(run.t, run.state[:, 12], color=col, lw=1.0, label=lab)
        for ev in run.mode_events:
            for ax in axes:
                ax.axvline(float(ev['t']), color=col, lw=0.8, ls=':')
    axes[0].axhline(-0.4, color='k', lw=0.6, ls='--')
    axes[0].set_ylabel('z - z_ref [m]')
    axes[1].set_ylabel('horizontal error [m]')
    axes[2].set_ylabel('rotation axis tilt [deg]')
    axes[3].set_ylabel('body z rate [rad/s]')
    axes[3].set_xlabel('t [s]')
    return _finish(fig, axes, runs, Path(path),
                   'Complete motor loss (dotted: switch to the reduced-attitude mode; '
                   'dashed: the paper\'s 0.4 m)')


def make_figures(runs: Sequence[RunData], out_dir: 'str | Path',
                 metrics: Optional[Sequence[dict]] = None) -> dict:
    """Write every figure into ``out_dir``; return ``{name: path}`` in report order."""
    if not runs:
        raise ValueError('make_figures: no runs')
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    return {
        'disturbance': plot_disturbance(runs, out / 'disturbance.png', metrics),
        'position': plot_position(runs, out / 'position.png'),
        'altitude': plot_altitude(runs, out / 'altitude.png'),
        'attitude': plot_attitude(runs, out / 'attitude.png'),
        'errors': plot_errors(runs, out / 'errors.png'),
        'motors': plot_motors(runs, out / 'motors.png'),
        **({'effectiveness': plot_effectiveness(runs, out / 'effectiveness.png')}
           if any(r.effectiveness is not None for r in runs) else {}),
        **({'motor_loss': plot_motor_loss(runs, out / 'motor_loss.png')}
           if any(r.mode_events for r in runs) else {}),
    }
