"""Start the node graph as processes, wait for the scenario's end, stop it cleanly.

This is ``aftdo run`` (and what the whole-graph tests and ``aftdo bench graph``
use). Each node runs its console script (``sim_node``, ...) with
``--ros-args --params-file config/nodes/<node>.yaml -p key:=value ...`` in an
environment with ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` and a private
``ROS_DOMAIN_ID`` (a fresh random one unless given). ``sim_node`` exits by
itself when sim time reaches the duration; the launcher then gives the
recorder ``drain_s`` to take the last messages and stops every other process
with SIGINT, then SIGTERM, then SIGKILL (each after a timeout). A node that
exits before tick 0 ends the run; one that dies mid-flight does not: it is
reported (``deaths``) and, with ``respawn``, restarted, while the graph's
stale-input policies keep the vehicle flying. The run fails (non-zero exit)
if any node exited early or with a non-zero code.

Output folder layout: ``DIR/bag`` (the recording), ``DIR/logs/<node>.log``
(stdout+stderr of each process), ``DIR/stats/<node>.json`` (publish/receive
counters written by each node at shutdown; sim_node also rewrites its file
about once per second of sim time, which is the launcher's progress signal),
``DIR/launch.json`` (the run's ``domain_id`` and ``namespace``, written before
any node starts so that ``aftdo fault --run DIR`` finds a running graph; at
the end also command lines, exit codes, wall time). The launch file
(``launch/aftdo.launch.py``) writes the same layout (``core.registry``).
"""
from dataclasses import dataclass, field
import json
import os
from pathlib import Path
import shutil
import signal
import subprocess
import sys
import time
from typing import Dict, List, Optional

from aftdo_ros import affinity, outside, topics
from aftdo_ros.core import paths
from aftdo_ros.core.errors import ConfigError
from aftdo_ros.core.registry import (BAG_DIR, DEFAULT_ESTIMATOR, ESTIMATOR_NODE, GRAPH_NODES,
                                     LOGS_DIR, RECORDER_NODE, STATS_DIR)
# GraphConfig is re-exported: callers import it from here
from aftdo_ros.graph_config import GraphConfig  # noqa: F401
from aftdo_ros.launch_support import CONTAINER, describe_exit, NODE_FLAG
from aftdo_ros.utils import check_settings, fresh_domain_id, progress_bar

RECORDER = RECORDER_NODE


#: set: the graph processes start through ``aftdo_ros.bench._profile.main`` (profiled)
PROFILE_ENV = 'AFTDO_PROFILE_DIR'


def node_command(name: str, profiled: bool = False) -> List[str]:
    """Return the argv prefix that starts node ``name`` (its console script, else ``-c``)."""
    script = Path(sys.executable).parent / name
    if script.is_file() and os.access(script, os.X_OK) and not profiled:
        return [str(script)]
    module = 'aftdo_ros.bench._profile' if profiled else 'aftdo_ros.nodes.entry'
    code = f'import sys; from {module} import main; sys.exit(main({name!r}))'
    return [sys.executable, '-c', code]


#: the stop signals a node is started with blocked (see :func:`spawn`)
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


def spawn(argv: List[str], **popen_kwargs) -> subprocess.Popen:
    """Start a node process with SIGINT and SIGTERM blocked until it can handle them.

    The child inherits the blocked mask through ``exec``; the node's entry
    point (:mod:`aftdo_ros.nodes.entry`) installs its handlers and then
    unblocks both, so a stop sent while the interpreter itself is still
    starting stays pending and ends the node cleanly (exit 0) instead of by
    the signal's default action. The launcher's own mask is blocked only for
    the ``fork``/``exec`` of the call.
    """
    old = signal.pthread_sigmask(signal.SIG_BLOCK, STOP_SIGNALS)
    try:
        return subprocess.Popen(argv, **popen_kwargs)
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


def _ros_value(value) -> str:
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, float):
        return repr(value)
    return str(value)


# Fast DDS transports of the node processes: the profile of
# topics.fastdds_profile_file (every topic over UDP loopback). Not shared memory: a node
# that dies (SIGKILL, crash) leaves its port behind, and a live writer matched to one of
# its readers blocked in publish() for the port's 1 s health check, once or twice, which
# cut the motors (the plant holds a command for hold_s). FASTDDS_BUILTIN_TRANSPORTS cannot
# do it: with ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST rmw_fastrtps sets its own shared
# memory and UDP transports (docs/nodes.md).
#: environment variables by which a user chose the Fast DDS transports (left alone)
FASTDDS_TRANSPORT_VARS = ('FASTDDS_BUILTIN_TRANSPORTS', 'FASTRTPS_DEFAULT_PROFILES_FILE',
                          'FASTDDS_DEFAULT_PROFILES_FILE')


class Graph:
    """The running node processes of one run.

    Use :meth:`start`, then :meth:`wait` (or poll :meth:`sim_done`), then
    :meth:`stop`; or :func:`run_graph` for all three.
    """

    def __init__(self, cfg: GraphConfig) -> None:
        cfg.validate()
        check_settings({**os.environ, **cfg.env})    # a malformed setting: refused here
        self.cfg = cfg
        self.out = Path(cfg.out).resolve()
        self.domain_id = int(cfg.domain_id) if cfg.domain_id is not None else fresh_domain_id()
        self.procs: Dict[str, subprocess.Popen] = {}
        self.argv: Dict[str, List[str]] = {}
        self.codes: Dict[str, Optional[int]] = {}
        self.failed: List[str] = []
        #: nodes that wrote all their output, then hung in the DDS teardown (stop())
        self.teardown_hung: List[str] = []
        self._logs = {}
        self.t_start = None
        #: nodes that died mid-flight: [{'node', 'exit_code', 'sim_time_s', 'wall_s'}, ...]
        self.deaths: List[dict] = []
        self.respawn = bool(cfg.respawn)
        self.respawn_off = False
        self.max_respawns = 3
        self.respawns: Dict[str, int] = {}
        self._dead = set()
        self._flying = False
        self._env = None
        self.scenario_path = str(paths.resolve('scenarios', cfg.scenario))
        #: the run's state estimator: the config's, else the scenario file's
        self.estimator = str(cfg.estimator or paths.load_yaml(
            'scenarios', self.scenario_path)[0].get('estimator', DEFAULT_ESTIMATOR))
        #: graph nodes that do not run: ``without``, and estimator_node unless shared
        self.left_out = set(cfg.without) | (set() if self.estimator == 'shared'
                                            else {ESTIMATOR_NODE})
        #: the process that holds sim_node (its end is the end of the run)
        self.lead = CONTAINER if cfg.compose else 'sim_node'
        #: process name -> CPUs it is pinned to (:mod:`aftdo_ros.affinity`; empty: none)
        self.pinning = affinity.placement(self.processes, CONTAINER, RECORDER,
                                          cfg.cpu_pin or cfg.env.get(affinity.PIN_ENV))

    @property
    def names(self) -> List[str]:
        """Node names of this run, start order."""
        return ([n for n in GRAPH_NODES if n not in self.left_out]
                + ([RECORDER] if self.cfg.record else []))

    @property
    def processes(self) -> List[str]:
        """Process names of this run, start order (recorder first, so it sees tick 0)."""
        return (([RECORDER] if self.cfg.record else [])
                + ([CONTAINER] if self.cfg.compose
                   else [n for n in GRAPH_NODES if n not in self.left_out]))

    def environment(self) -> Dict[str, str]:
        """Return the environment of the node processes.

        Fast DDS: the profile of :func:`aftdo_ros.topics.fastdds_profile_file`
        (user data over UDP loopback, no shared memory) in
        ``FASTRTPS_DEFAULT_PROFILES_FILE``, unless the caller chose the
        transports (``FASTDDS_BUILTIN_TRANSPORTS`` or a Fast DDS XML profiles
        file in the environment, or ``GraphConfig.env``).
        """
        env = dict(os.environ)
        env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
        env['ROS_DOMAIN_ID'] = str(self.domain_id)
        if not any(env.get(k) for k in FASTDDS_TRANSPORT_VARS):
            env[topics.FASTDDS_PROFILE_ENV] = topics.fastdds_profile_file()
        # each node arms prctl(PR_SET_PDEATHSIG) against this process (nodes.process)
        env['AFTDO_PARENT_PID'] = str(os.getpid())
        env.setdefault('PYTHONUNBUFFERED', '1')
        env.setdefault('AMENT_PREFIX_PATH', sys.prefix)
        env.update(self.cfg.env)
        return env

    def node_argv(self, name: str) -> List[str]:
        """Return the full command line of node ``name`` (or of the container)."""
        profiled = name != RECORDER and bool({**os.environ, **self.cfg.env}.get(PROFILE_ENV))
        if name == CONTAINER:
            argv = node_command(CONTAINER, profiled)
            for node in GRAPH_NODES:
                if node not in self.left_out:
                    argv += [NODE_FLAG, node] + self.node_ros_args(node)
            return argv
        return node_command(name, profiled) + self.node_ros_args(name)

    def node_ros_args(self, name: str) -> List[str]:
        """Return node ``name``'s ``--ros-args ...`` (parameter file, overrides, namespace)."""
        cfg = self.cfg
        argv = ['--ros-args']
        params_file = paths.config_dir() / 'nodes' / f'{name}.yaml'
        if params_file.is_file():
            argv += ['--params-file', str(params_file)]
        params = {}
        if name == RECORDER:
            params['output'] = str(self.out / BAG_DIR)
        else:
            params.update({'scenario': self.scenario_path, 'mode': cfg.mode,
                           'controller': cfg.controller, 'observer': cfg.observer,
                           'stats_file': str(self.out / STATS_DIR / f'{name}.json')})
            if cfg.seed is not None:
                params['seed'] = int(cfg.seed)
            if cfg.duration is not None:
                params['duration'] = float(cfg.duration)
            if cfg.noise_scale is not None:
                params['noise_scale'] = float(cfg.noise_scale)
            if cfg.model:
                params['model'] = str(cfg.model)
            params['estimator'] = self.estimator
            params['expect_recorder'] = bool(cfg.record)
            if cfg.extra_subscribers:
                params['extra_subscribers'] = ','.join(cfg.extra_subscribers)
            if cfg.without:
                params.update(self.outside_params(name))
        params['use_sim_time'] = cfg.mode == 'lockstep'
        params.update(cfg.params.get(name, {}))
        for key, value in params.items():
            argv += ['-p', f'{key}:={_ros_value(value)}']
        if cfg.namespace:
            argv += ['-r', f'__ns:=/{cfg.namespace.strip("/")}']
        return argv

    def outside_params(self, name: str) -> dict:
        """Parameters of graph node ``name`` in a run with nodes left out (aftdo_ros.outside)."""
        return outside.node_params(name, tuple(self.cfg.without), self.cfg.outside_nodes,
                                   self.cfg.controller, self.cfg.controller_name)

    def check_out(self) -> None:
        """Refuse an output folder that is a file or holds a run (unless ``force``).

        With ``force`` the old run's bag, logs, stats and launch.json are
        removed first; nothing else in the folder is touched.
        """
        out = self.out
        if out.exists() and not out.is_dir():
            raise ConfigError(f'out: {out} is a file, not a folder')
        old = [out / n for n in (BAG_DIR, LOGS_DIR, STATS_DIR, 'launch.json')
               if (out / n).exists()]
        if old and not self.cfg.force:
            raise ConfigError(f'out: {out} already holds a run ({", ".join(p.name for p in old)}'
                              '): choose a new --out or give --force to replace it')
        for p in old:
            if p.is_dir() and not p.is_symlink():
                shutil.rmtree(p)
            else:
                p.unlink()

    def start(self) -> None:
        """Start every node process (recorder first, so it sees tick 0)."""
        self.check_out()
        (self.out / LOGS_DIR).mkdir(parents=True, exist_ok=True)
        (self.out / STATS_DIR).mkdir(parents=True, exist_ok=True)
        env = self.environment()
        self._env = env
        self.t_start = time.monotonic()
        self._write_run_info({'state': 'running', 'pid': os.getpid()})
        for name in self.processes:
            argv = self.node_argv(name)
            log = open(self.out / LOGS_DIR / f'{name}.log', 'wb')
            self._logs[name] = log
            self.argv[name] = argv
            self.procs[name] = spawn(argv, stdout=log, stderr=subprocess.STDOUT,
                                     stdin=subprocess.DEVNULL, env=env)
            affinity.pin(self.procs[name].pid, self.pinning.get(name))

    def poll(self) -> Dict[str, Optional[int]]:
        """Return the current exit code of every process (None while running)."""
        return {name: p.poll() for name, p in self.procs.items()}

    def sim_done(self) -> bool:
        """True once sim_node's process has exited."""
        return self.procs[self.lead].poll() is not None

    def early_exits(self) -> List[str]:
        """Processes other than sim_node's that exited before being stopped."""
        return [n for n, c in self.poll().items() if c is not None and n != self.lead]

    def progress(self) -> Optional[float]:
        """Return sim_node's sim time (s) from its stats file, or None before the first.

        sim_node rewrites ``stats/sim_node.json`` (atomically) about once per
        second of sim time and at its end; ``sim_time_s`` is the time reached.
        """
        try:
            st = json.loads((self.out / STATS_DIR / 'sim_node.json').read_text())
            return float(st['sim_time_s'])
        except (OSError, ValueError, KeyError, TypeError):
            return None

    def flying(self) -> bool:
        """True once sim_node has started tick 0 (its log says so)."""
        if not self._flying:
            try:
                self._flying = b'starting tick 0' in (
                    self.out / LOGS_DIR / f'{self.lead}.log').read_bytes()
            except OSError:
                pass
        return self._flying

    def _on_death(self, name: str) -> None:
        """A node other than sim_node exited mid-flight: record it, respawn it if asked."""
        code = self.procs[name].returncode
        t_sim = self.progress()
        self.deaths.append({'node': name, 'exit_code': code, 'sim_time_s': t_sim,
                            'wall_s': round(time.monotonic() - self.t_start, 3)})
        if name not in self.failed:
            self.failed.append(name)
        when = f'sim time ~{t_sim:.1f} s' if t_sim is not None else 'early in the flight'
        n = self.respawns.get(name, 0)
        if (self.respawn and not self.respawn_off and name != RECORDER
                and n < self.max_respawns):
            self.respawns[name] = n + 1
            argv = [a.replace(f'{name}.json', f'{name}.respawn{n + 1}.json')
                    for a in self.argv[name]]
            self._logs[name].close()
            log = open(self.out / LOGS_DIR / f'{name}.log', 'ab')
            log.write(f'\n--- aftdo run: respawn #{n + 1} ---\n'.encode())
            log.flush()
            self._logs[name] = log
            self.procs[name] = spawn(argv, stdout=log, stderr=subprocess.STDOUT,
                                     stdin=subprocess.DEVNULL, env=self._env)
            affinity.pin(self.procs[name].pid, self.pinning.get(name))
            print(f'\naftdo run: {name} exited (code {code}) at {when}: respawned '
                  f'(#{n + 1})', file=sys.stderr, flush=True)
        else:
            self._dead.add(name)
            print(f'\naftdo run: {name} exited (code {code}) at {when}: the flight goes on '
                  'without it' + ('' if self.respawn or name == RECORDER else
                                  ' (--respawn restarts it)'), file=sys.stderr, flush=True)

    def wait(self, timeout: Optional[float] = None, progress: bool = False) -> bool:
        """Wait for sim_node to finish; return False on a timeout or a failed start.

        A node that exits before tick 0 ends the run at once (nothing flew).
        One that exits mid-flight does not: it is reported (:attr:`deaths`,
        ``failed``) and, with ``respawn``, started again (at most
        ``max_respawns`` times; never the recorder, whose bag folder exists);
        the graph's stale-input policies keep the vehicle flying meanwhile.
        ``progress``: a tqdm bar of the sim time on stderr, shown only when
        stderr is a terminal (:func:`aftdo_ros.utils.progress_bar`).
        """
        bar = None
        if progress:
            bar = progress_bar(self.cfg.duration, desc='sim time', unit='s')
        try:
            return self._wait(timeout, bar)
        finally:
            if bar is not None:
                bar.close()

    def _wait(self, timeout: Optional[float], bar) -> bool:
        last_print = 0.0
        while True:
            done = self.sim_done()
            early = [n for n in self.early_exits() if n not in self._dead]
            if early and not self.flying():
                print(f'aftdo run: node(s) exited before the start: {", ".join(early)} '
                      f'(see {self.out / "logs"})', file=sys.stderr)
                self.failed += early
                return False
            for name in early:
                if done:            # died during the flight; nothing left to respawn for
                    self.respawn_off = True
                self._on_death(name)
            if done:
                self._show(bar)
                return self.procs[self.lead].returncode == 0
            now = time.monotonic()
            if timeout is not None and now - self.t_start > timeout:
                print(f'aftdo run: timeout after {timeout:.0f} s', file=sys.stderr)
                self.failed.append('timeout')
                return False
            if bar is not None and now - last_print >= 1.0:
                self._show(bar)
                last_print = now
            time.sleep(0.05)

    def _show(self, bar) -> None:
        t = self.progress() if bar is not None else None
        if t is not None and not bar.disable:
            bar.n = round(t, 1)
            bar.refresh()

    def kill(self, name: str, sig: int = signal.SIGKILL) -> None:
        """Send ``sig`` to node ``name`` (tests: a node dying mid-flight)."""
        self.procs[name].send_signal(sig)

    def stop(self, drain_s: float = 0.5, sigint_timeout: float = 10.0,
             sigterm_timeout: float = 5.0) -> Dict[str, Optional[int]]:
        """Stop every process (SIGINT, then SIGTERM, then SIGKILL); return exit codes."""
        if self.procs.get(self.lead) and self.procs[self.lead].poll() is None:
            drain_s = 0.0
        time.sleep(drain_s)
        killed = set()
        forced = set()      # needed SIGTERM or SIGKILL to leave
        # Graph nodes first, recorder last, so it receives all it can.
        groups = [[n for n in self.procs if n != RECORDER], [RECORDER]]
        for group in groups:
            live = [n for n in group if n in self.procs and self.procs[n].poll() is None]
            for sig, limit in ((signal.SIGINT, sigint_timeout), (signal.SIGTERM, sigterm_timeout),
                               (signal.SIGKILL, 5.0)):
                live = [n for n in live if self.procs[n].poll() is None]
                if not live:
                    break
                for n in live:
                    self.procs[n].send_signal(sig)
                    if sig != signal.SIGINT:
                        forced.add(n)
                    if sig == signal.SIGKILL:
                        killed.add(n)
                deadline = time.monotonic() + limit
                while time.monotonic() < deadline and any(
                        self.procs[n].poll() is None for n in live):
                    time.sleep(0.02)
        for n, p in self.procs.items():
            p.wait()
            self.codes[n] = p.returncode
        for log in self._logs.values():
            log.close()
        # a node that wrote its final stats ('closed': its work is all written) and then
        # hung in the DDS teardown until SIGTERM/SIGKILL: reported, not a failed run
        stats = self.stats()
        self.teardown_hung = sorted(n for n in forced if self.codes.get(n) != 0
                                    and stats.get(n, {}).get('closed'))
        for n in self.teardown_hung:
            print(f'aftdo run: {n} wrote all its output, then hung in its DDS teardown: '
                  f'ended with {self.codes[n]} (stacks in its log)', file=sys.stderr,
                  flush=True)
        self.failed += [n for n, c in self.codes.items()
                        if c != 0 and n not in self.failed and n not in self.teardown_hung]
        self._write_summary(killed)
        return dict(self.codes)

    def stats(self) -> Dict[str, dict]:
        """Return the stats JSON of every node that wrote one."""
        out = {}
        for f in sorted((self.out / STATS_DIR).glob('*.json')):
            try:
                out[f.stem] = json.loads(f.read_text())
            except (OSError, ValueError):
                pass
        return out

    @property
    def namespace(self) -> str:
        """The vehicle namespace of the run ('' for the root, else ``/name``)."""
        ns = self.cfg.namespace.strip('/')
        return f'/{ns}' if ns else ''

    def _write_run_info(self, extra: dict) -> None:
        """Write ``DIR/launch.json``: the run's domain, namespace and configuration + ``extra``.

        Written whole to a temporary file, then renamed, so a reader never sees half.
        """
        info = {'domain_id': self.domain_id, 'namespace': self.namespace,
                'mode': self.cfg.mode, 'scenario': self.scenario_path,
                'controller': self.cfg.controller, 'observer': self.cfg.observer,
                'without': list(self.cfg.without), 'record': bool(self.cfg.record)}
        info.update(extra)
        tmp = self.out / 'launch.json.tmp'
        tmp.write_text(json.dumps(info, indent=1))
        os.replace(tmp, self.out / 'launch.json')

    def _write_summary(self, killed) -> None:
        wall = time.monotonic() - self.t_start if self.t_start else 0.0
        self._write_run_info({'state': 'finished', 'compose': self.cfg.compose,
                              'wall_s': wall, 'exit_codes': self.codes,
                              'sigkilled': sorted(killed), 'failed': self.failed,
                              'argv': self.argv, 'deaths': self.deaths,
                              'respawns': self.respawns,
                              'cpu_pin': {n: sorted(c) for n, c in self.pinning.items()},
                              'teardown_hung': list(self.teardown_hung)})


def failure_reasons(out: Path, codes: Dict[str, Optional[int]]) -> Dict[str, str]:
    """Return ``{node: 'exit N: <its last error line>'}`` of every node that exited non-zero.

    The line is the last one of ``out/logs/<node>.log`` that mentions an
    error (``error``, ``Error``, ``Traceback``, ``ERROR``), else its last line.
    """
    out_map = {}
    for node, code in codes.items():
        if code == 0:
            continue
        line = ''
        try:
            lines = [x.strip() for x in (Path(out) / LOGS_DIR / f'{node}.log').read_text(
                errors='replace').splitlines() if x.strip()]
        except OSError:
            lines = []
        hits = [x for x in lines if 'error' in x.lower() or x.startswith('Traceback')]
        line = (hits or lines or [''])[-1]
        what = 'did not exit' if code is None else f'exit {code} ({describe_exit(code)})'
        out_map[node] = f'{what}: {line}' if line else what
    return out_map


@dataclass
class RunResult:
    """Outcome of :func:`run_graph`."""

    ok: bool
    codes: Dict[str, Optional[int]]
    failed: List[str]
    out: Path
    bag: Optional[Path]
    stats: Dict[str, dict]
    wall_s: float
    domain_id: int
    deaths: List[dict] = field(default_factory=list)


def run_graph(cfg: GraphConfig, timeout: Optional[float] = None,
              progress: bool = False) -> RunResult:
    """Start the graph, wait for the end of the scenario, stop it; return the outcome."""
    graph = Graph(cfg)
    t0 = time.monotonic()
    ok = False
    try:
        graph.start()
        ok = graph.wait(timeout=timeout, progress=progress)
    except KeyboardInterrupt:
        graph.failed.append('interrupted')
    finally:
        codes = graph.stop()
    hung = set(graph.teardown_hung)
    ok = ok and all(c == 0 or n in hung for n, c in codes.items()) and not graph.failed
    bag = graph.out / BAG_DIR if cfg.record else None
    return RunResult(ok=ok, codes=codes, failed=list(graph.failed), out=graph.out, bag=bag,
                     stats=graph.stats(), wall_s=time.monotonic() - t0,
                     domain_id=graph.domain_id, deaths=list(graph.deaths))
