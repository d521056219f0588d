"""Run one scenario with several controllers, keep each bag, and write the comparison report.

:func:`compare` is ``aftdo compare``. Each controller runs either through the
ROS 2 node graph (default: :func:`aftdo_ros.launcher.run_graph`, lockstep or
real time; the recorder's bag lands in ``DIR/<controller>/bag``, logs and
stats beside it) or offline (``offline=True``: :func:`aftdo_ros.core.simulator.simulate`
with :class:`aftdo_ros.recording.offline.OfflineBagRecorder` writing
``DIR/<controller>/bag``). Every bag is then read back with
:func:`~aftdo_ros.analysis.rundata.load_run`, so the numbers in the report are
exactly what ``aftdo analyze`` prints for those bags, and
:func:`~aftdo_ros.analysis.report.write_report` writes ``DIR/report.md``.

A ``preset`` override is applied by writing the effective scenario file to
``DIR/<scenario>.yaml`` (same name, so paper_a/paper_b are still recognised)
and running that file.
"""
from __future__ import annotations

from dataclasses import dataclass, field
import json
from pathlib import Path
import shutil
import sys
import time
from typing import Callable, List, Optional, Sequence, TextIO

import yaml

from aftdo_ros.analysis import ablation as ab
from aftdo_ros.analysis import seeds as bm
from aftdo_ros.analysis.observer_table import INPUTS as OBSERVER_INPUTS, observer_table
from aftdo_ros.analysis.observer_table import table_lines as observer_table_lines
from aftdo_ros.analysis.observer_table import write_observers_json
from aftdo_ros.analysis.paper import is_paper_scenario
from aftdo_ros.analysis.report import table3_text, write_report
from aftdo_ros.analysis.rundata import load_run
from aftdo_ros.core import paths
from aftdo_ros.core.errors import ConfigError
from aftdo_ros.core.metrics import compute_metrics
from aftdo_ros.core.plant.params import load_preset
from aftdo_ros.core.registry import check_controller, check_observer, CONTROLLERS, MODES
from aftdo_ros.core.scenario import load_scenario
from aftdo_ros.core.simulator import run_info, simulate
from aftdo_ros.launcher import GraphConfig, run_graph
from aftdo_ros.recording.offline import OfflineBagRecorder

__all__ = ['compare', 'CompareResult', 'parse_controllers', 'MODES']


@dataclass
class CompareResult:
    """Outcome of :func:`compare`.

    Attributes
    ----------
    report : Path
        ``DIR/report.md``.
    bags : list of Path
        One bag per controller, in order.
    metrics : list of dict
        :func:`compute_metrics` of each bag.
    table : str
        The Table 3 comparison as printed.
    failed : list of str
        Controllers whose run reported a failure (graph path: a node failed).
    wall_s : list of float
        Wall time of each run, s.
    benchmark : dict, optional
        benchmark.json's content (``seeds`` > 0).
    ablation : Path, optional
        ``DIR/ablation.json`` (``ablation``).
    """

    report: Path
    bags: List[Path]
    metrics: List[dict]
    table: str
    failed: List[str] = field(default_factory=list)
    wall_s: List[float] = field(default_factory=list)
    benchmark: Optional[dict] = None
    ablation: Optional[Path] = None


def parse_controllers(text: 'str | Sequence[str]') -> list:
    """Parse ``'aftdo,smc,adrc'`` into a validated list (ConfigError names ``controllers``)."""

    items = text.split(',') if isinstance(text, str) else list(text)
    names = [s.strip() for s in items if s.strip()]
    if not names:
        raise ConfigError('controllers: empty list')
    for n in names:
        check_controller(n, 'controllers')
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ConfigError(f'controllers: listed twice: {", ".join(dup)}')
    return names


def _scenario_arg(scenario: str, preset: Optional[str], out: Path) -> str:
    """The scenario to run: the name/path, or an effective file with the preset replaced."""
    if preset is None:
        return scenario

    load_preset(preset)  # validate early (ConfigError naming the preset)
    try:
        src = paths.resolve('scenarios', scenario)
    except FileNotFoundError as exc:
        raise ConfigError(f'scenario: {exc}') from None
    data = yaml.safe_load(Path(src).read_text()) or {}
    data['preset'] = preset
    dst = out / f'{Path(src).stem}.yaml'
    dst.write_text(f'# {src} with preset: {preset} (written by aftdo compare)\n'
                   + yaml.safe_dump(data, sort_keys=False))
    return str(dst)


def _progress_printer(stream: TextIO, prefix: str, dt: float, every_s: float = 2.0):
    """``progress(k, n)`` callback printing the sim time reached, one line every ``every_s``."""
    last = [None]

    def cb(k: int, n: int) -> None:
        now = time.monotonic()
        if last[0] is None or now - last[0] >= every_s or k >= n:
            last[0] = now
            stream.write(f'{prefix} sim t = {k * dt:.2f} / {n * dt:.2f} s\n')
            stream.flush()
    return cb


def _run_offline(scenario_arg: str, controller: str, bag: Path, seed, duration,
                 stream: TextIO, prefix: str, bench: Optional[dict] = None) -> bool:

    scn = load_scenario(scenario_arg, seed=seed, duration=duration, **(bench or {}))
    observer = check_observer(None, controller)
    sink = OfflineBagRecorder(str(bag), info=run_info(scn, controller, observer))
    try:
        res = simulate(scn, controller, observer, sink=sink,
                       progress=_progress_printer(stream, prefix, scn.control_dt))
    finally:
        sink.close()
    if res.loss_of_control.get('lost'):
        stream.write(f'{prefix} loss of control at {res.loss_of_control["time_s"]:.2f} s '
                     f'({res.loss_of_control["reason"]})\n')
    return True


def _run_graph(scenario_arg: str, controller: str, run_dir: Path, mode: str, seed, duration,
               stream: TextIO, prefix: str, timeout: Optional[float],
               bench: Optional[dict] = None) -> bool:

    how = 'composed' if (bench or {}).get('compose') else 'separate processes'
    stream.write(f'{prefix} starting the node graph ({mode}, {how})\n')
    stream.flush()
    # a comparison flies only the scenario's schedule: runtime commands are refused
    cfg = GraphConfig(scenario=scenario_arg, controller=controller, mode=mode,
                      out=str(run_dir), seed=seed, duration=duration, record=True,
                      params={'fault_injector_node': {'commands_enabled': False}},
                      **(bench or {}))
    res = run_graph(cfg, timeout=timeout, progress=True)
    if not res.ok:
        stream.write(f'{prefix} graph run failed: {", ".join(res.failed) or res.codes} '
                     f'(logs in {run_dir / "logs"})\n')
    return bool(res.ok)


def _expected_info(scenario_arg: str, controller: str, seed, duration,
                   bench: Optional[dict] = None) -> dict:
    """The run/info an offline run of the same scenario and controller would record."""

    scn = load_scenario(scenario_arg, seed=seed, duration=duration, **(bench or {}))
    return run_info(scn, controller, check_observer(None, controller))


def compare(scenario: str, controllers: 'str | Sequence[str]', out_dir: 'str | Path', *,
            offline: bool = False, mode: str = 'lockstep', seed: Optional[int] = None,
            preset: Optional[str] = None, duration: Optional[float] = None,
            force: bool = False, timeout: Optional[float] = None,
            noise_scale: Optional[float] = None, model: Optional[str] = None,
            estimator: Optional[str] = None, seeds: int = 0,
            robustness_scales: Optional[Sequence[float]] = None,
            stream: Optional[TextIO] = None,
            title: Optional[str] = None,
            on_run: Optional[Callable[[str, Path], None]] = None,
            compose: bool = True, ablation: bool = False,
            ablation_laws: Optional[Sequence[str]] = None) -> CompareResult:
    """Run ``scenario`` once per controller, keep the bags, write the report.

    Parameters
    ----------
    scenario : str
        Scenario name (``paper_b``) or YAML path.
    controllers : str or sequence of str
        ``'aftdo,smc,adrc'`` or a list.
    out_dir : str or Path
        Output folder: ``<controller>/bag`` per run, ``report.md``, figures.
    offline : bool
        Use the offline simulator instead of the node graph.
    mode : str
        Graph time mode, ``lockstep`` or ``realtime`` (ignored offline).
    seed, duration : optional
        Scenario overrides (seed, duration in s).
    preset : str, optional
        Vehicle preset override.
    noise_scale : float, optional
        Scale of the scenario's sensor noise (0 = off; None = the scenario's).
    model : str, optional
        ``'exact'``: the controllers' model is the plant (None: the scenario's).
    estimator : str, optional
        ``'shared'`` or ``'none'``: the controllers' and the observer's input (None:
        the scenario's; docs/estimation.md).
    seeds : int
        Also fly ``seeds`` seeds offline (from the scenario's seed on) and add their
        median and 10-90 % ranges, the measured observer bandwidths, the observer
        table on common data and the paper caveats to the report
        (``analysis.seeds``, ``benchmark.json``, ``observers.json``); 0: not.
    robustness_scales : sequence of float, optional
        Noise scales of the robustness curve over those seeds (None: no curve).
    force : bool
        Replace existing ``<controller>/`` run folders in ``out_dir``.
    timeout : float, optional
        Wall-clock limit per graph run, s.
    stream : file, optional
        Where progress goes (default ``sys.stderr``).
    title : str, optional
        Report title.
    on_run : callable, optional
        Called as ``on_run(controller, bag_path)`` after each run.
    compose : bool
        Graph runs: the five graph nodes in one process (``aftdo run
        --compose``; the default: the same messages as separate processes,
        bit for bit, in less wall time); False: one process per node.
    ablation : bool
        Also fly the ablation over the ``seeds`` seeds (``analysis.ablation``: every law
        x its own, the AFTDO and no observer x estimator shared and none x noise x1
        and x2), write ``ablation.json`` and its report section. Needs ``offline``
        and ``seeds >= 1``.
    ablation_laws : sequence of str, optional
        The ablation's laws (default every family of ``registry.CONTROLLERS``).

    Raises
    ------
    ConfigError
        Bad controller list, mode, preset or scenario; an existing run folder
        without ``force``; ``ablation`` without ``offline`` or without seeds.
    """
    stream = stream if stream is not None else sys.stderr
    names = parse_controllers(controllers)
    if ablation:
        _check_ablation(offline, seeds, ablation_laws)
    if mode not in MODES:
        raise ConfigError(f'mode: {mode!r} is not one of {", ".join(MODES)}')
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise ConfigError(f'out: {out} is a file, not a folder')
    if out.is_dir() and any(out.iterdir()) and not force:
        raise ConfigError(f'out: {out} already exists and is not empty (use --force to write '
                          'into it)')
    out.mkdir(parents=True, exist_ok=True)
    for name in names:
        run_dir = out / name
        if run_dir.exists():
            if not force:
                raise ConfigError(f'out: {run_dir} already exists (use --force to replace it)')
            shutil.rmtree(run_dir)
    scenario_arg = _scenario_arg(scenario, preset, out)
    bench = {'noise_scale': noise_scale, 'model': model, 'estimator': estimator}
    if offline:  # validate the scenario before the first run
        load_scenario(scenario_arg, seed=seed, duration=duration, **bench)

    bags, failed, walls = [], [], []
    for i, name in enumerate(names):
        prefix = f'[{i + 1}/{len(names)}] {name}:'
        run_dir = out / name
        run_dir.mkdir(parents=True)
        bag = run_dir / 'bag'
        t0 = time.monotonic()
        if offline:
            ok = _run_offline(scenario_arg, name, bag, seed, duration, stream, prefix, bench)
        else:
            ok = _run_graph(scenario_arg, name, run_dir, mode, seed, duration, stream, prefix,
                            timeout, dict(bench, compose=compose))
        walls.append(time.monotonic() - t0)
        if not ok:
            failed.append(name)
        if not bag.exists():
            raise RuntimeError(f'{name}: no bag was written to {bag}')
        bags.append(bag)
        stream.write(f'{prefix} done in {walls[-1]:.1f} s wall, bag {bag}\n')
        stream.flush()
        if on_run is not None:
            on_run(name, bag)

    stream.write('reading the bags and writing the report\n')
    runs = [load_run(b) for b in bags]
    for name, run in zip(names, runs):
        if not run.info.get('controller'):
            # The bag lost its run/info (transient-local message not recorded): use what
            # this comparison ran, so labels, Table 3 rows and saturation limits still work.
            run.info = {**_expected_info(scenario_arg, name, seed, duration, bench),
                        **run.info, 'info_source': 'aftdo compare (no run/info in the bag)'}
            stream.write(f'warning: {name}: bag has no run/info; using the scenario\'s\n')
    metrics = [compute_metrics(r) for r in runs]
    bench_out = None
    extra = None
    if seeds and int(seeds) > 0:
        bench_out, extra = _benchmark(scenario_arg, names, metrics, int(seeds), seed, duration,
                                      bench, robustness_scales, stream, out, graph=not offline)
    ablation_path = None
    if ablation:
        ablation_path = out / 'ablation.json'
        extra = (extra or []) + _ablation(scenario_arg, bench_out['seeds'], duration,
                                          bench.get('model'), ablation_laws, stream, out)
    report = write_report(runs, out, metrics=metrics, title=title, extra_sections=extra)
    table = table3_text(metrics)
    return CompareResult(report=report, bags=bags, metrics=metrics, table=table,
                         failed=failed, wall_s=walls, benchmark=bench_out,
                         ablation=ablation_path)


def _benchmark(scenario_arg, names, metrics, n_seeds, seed, duration, bench, scales, stream,
               out: Path, graph: bool = True):
    """The offline multi-seed benchmark of ``analysis.seeds``; writes benchmark.json
    and, for a scenario with a fault, observers.json (``analysis.observer_table``: every
    observer replayed on AFTDO-FTC's flight of the first seed, or the first
    controller's).

    ``metrics`` are those of the comparison's own runs (one per controller); each is
    compared with the multi-seed run of its seed: ``graph_vs_offline`` (and the report's
    agreement line) when they were graph runs (``graph``), ``bag_vs_offline`` (the
    recorded offline bag against the simulator's result, not in the report) otherwise.
    """

    sc0 = load_scenario(scenario_arg, seed=seed, duration=duration, **bench)
    seeds = list(range(sc0.seed, sc0.seed + n_seeds))
    t0 = time.monotonic()
    stream.write(f'benchmark: {len(names)} controllers x {n_seeds} seeds offline\n')
    stream.flush()
    by = bm.run_seeds(scenario_arg, names, seeds, duration=duration, **bench)
    summary = bm.summarise(by)
    agree = {c: bm.agreement(m, by[c][0]) for c, m in zip(names, metrics)}
    graph_agree = agree if graph else None
    robust = None
    if scales:
        stream.write(f'benchmark: robustness curve over noise scales '
                     f'{", ".join(f"{k:g}" for k in scales)}\n')
        stream.flush()
        robust = bm.robustness(scenario_arg, names, seeds, scales=scales,
                               model=bench.get('model'), duration=duration,
                               estimator=bench.get('estimator'))
    bws = bm.observer_bandwidths(sc0)
    obs_lines = []
    flown = 'aftdo' if 'aftdo' in names else names[0]
    flight = simulate(sc0, flown)
    if flight.fault_time is not None:
        stream.write(f'benchmark: every observer on {flown}\'s flight (observers.json)\n')
        stream.flush()
        obs_table = observer_table(sc0, flight, inputs=OBSERVER_INPUTS)
        write_observers_json(obs_table, out)
        obs_lines = observer_table_lines(obs_table)
    data = {'scenario': sc0.name, 'seeds': seeds, 'noise': sc0.describe_noise(),
            'model': sc0.describe_model(), 'summary': summary, 'graph_vs_offline': graph_agree,
            'bag_vs_offline': None if graph else agree,
            'observer_bandwidths': bws, 'robustness': robust,
            'per_seed': {c: ms for c, ms in by.items()},
            'wall_time_s': time.monotonic() - t0}
    (out / 'benchmark.json').write_text(json.dumps(data, indent=1, default=str) + '\n')
    stream.write(f'benchmark: done in {data["wall_time_s"]:.1f} s\n')
    lines = bm.report_sections(sc0.name, summary, seeds=seeds, noise=sc0.describe_noise(),
                               model=sc0.describe_model(), bandwidths=bws, robust=robust,
                               graph_agreement=graph_agree, paper=is_paper_scenario(sc0.name))
    return data, lines + obs_lines


def _check_ablation(offline: bool, seeds, laws) -> None:
    """ConfigError unless the ablation can run: offline, with seeds, known laws."""
    if not offline:
        raise ConfigError('ablation: --ablation runs only with --offline (its hundreds of '
                          'runs are offline runs; add --offline)')
    if not seeds or int(seeds) < 1:
        raise ConfigError('ablation: --ablation needs --seeds N with N >= 1')
    if laws is not None:
        for law in laws:
            check_controller(law, 'ablation')


def _ablation(scenario_arg, seeds, duration, model, laws, stream, out: Path) -> list:
    """Fly the ablation (``analysis.ablation``), write ablation.json, return its report
    lines; the observer table is the benchmark's ``observers.json`` when it was written."""
    laws = list(laws) if laws is not None else list(CONTROLLERS)
    n = len(ab.configurations(laws)) * len(seeds)
    stream.write(f'ablation: {n} offline runs ({len(laws)} laws, seeds {seeds[0]}..'
                 f'{seeds[-1]})\n')
    stream.flush()
    res = ab.run_ablation(scenario_arg, seeds, laws=laws, model=model, duration=duration)
    obs_path = out / 'observers.json'
    obs = json.loads(obs_path.read_text()) if obs_path.exists() else None
    sc0 = load_scenario(scenario_arg, seed=seeds[0], duration=duration, model=model)
    data = ab.to_json(res, scenario=sc0.name, seeds=seeds, laws=laws,
                      noise_scales=ab.NOISE_SCALES, model=sc0.describe_model(),
                      observer_table=obs)
    ab.write_ablation_json(data, out)
    stream.write(f'ablation: done in {res["wall_time_s"]:.1f} s (ablation.json)\n')
    return ab.section_lines(data)
