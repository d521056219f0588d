"""Where a tick goes: wall and CPU time per callback, publish, message build and executor.

Switched on for the graph's processes (each node, or the composed
``graph_container``) by the environment variable ``AFTDO_PROFILE_DIR``
(:data:`ENV`): the launcher then starts them through :func:`main` (the
profiled entry point), which calls :func:`install` and then the process's
usual entry point (:func:`aftdo_ros.nodes.entry.main`). :func:`install`
wraps, for every graph node of the process:

* each subscription callback (``GraphNode.subscribe``): ``callback``,
  keyed by topic; its time is the callback's own code (the stage call, the
  conversions to numpy and the bookkeeping), without what is counted below;
* ``GraphNode.publish``: ``publish``, keyed by topic (serialisation, the DDS
  write and, within one process, the delivery to the local readers);
* the message builders and readers of :mod:`aftdo_ros.messages` and
  :mod:`aftdo_ros.serialized` (``odometry_cdr``, ``state_from_odometry``,
  ...): ``build`` and ``read``, keyed by function;
* timer callbacks (``GraphNode.guarded_timer``): ``timer``;
* ``run_step`` (the loop's per-turn checks): ``step``;
* the executor's ``spin_once`` (:func:`aftdo_ros.nodes.process.make_executor`
  returns a wrapper): ``executor``, the time inside ``spin_once`` outside
  every callback: waiting for work, taking (and deserialising) the messages,
  dispatching them. Its thread CPU time is the executor's cost; wall minus
  CPU is mostly the wait.

Every frame counts its own time only (exclusive: a callback's publishes are
counted under ``publish``), in wall (``perf_counter``) and in thread CPU
(``thread_time``) seconds, with the number of calls. At exit the process
writes ``$AFTDO_PROFILE_DIR/<process>.json``:
``{'process', 'window_cpu_s', 'window_wall_s', 'entries': [{'node', 'kind',
'key', 'calls', 'wall_s', 'cpu_s'}, ...]}``; the totals count from the
process's first subscription callback, ``window_*`` is the process CPU (every
thread: the DDS threads too) and the wall time from the first to the last
callback. The timing itself costs about 2 us per frame.
"""
import atexit
import functools
import json
import os
from pathlib import Path
import sys
import time
from typing import Dict, List, Tuple

from aftdo_ros import messages, serialized
from aftdo_ros.bench import _baseline
from aftdo_ros.nodes import entry, graph_node
from aftdo_ros.nodes import process as node_process

#: environment variable naming the folder of the profile files (unset: no profiling)
ENV = 'AFTDO_PROFILE_DIR'
#: environment variable: baselines put back in the profiled process, comma-separated
#: (:func:`aftdo_ros.bench._baseline.install`: ``cdr``: message objects instead of the
#: serialized builders; ``messages``: that, with the field-by-field builders;
#: ``readers``: every stream deserialized by rclpy, none taken raw;
#: ``odometry_message``: only odometry taken raw, read into a message, not a view;
#: ``odometry_view_only``: only odometry taken raw (a view);
#: ``tf_message``: the live /tf built as a TFMessage, serialised by rclpy)
BASELINE_ENV = 'AFTDO_PROFILE_BASELINE'

#: message builders (numpy -> message) and readers (message -> numpy) that are timed
BUILDERS = ('odometry', 'accel', 'joint_state', 'effectiveness_state', 'reference',
            'quaternion', 'vector3', 'thrust', 'wind', 'clock', 'json_string', 'to_time')
#: the serialized builders and readers of :mod:`aftdo_ros.serialized` that are timed
SERIALIZED_BUILDERS = ('odometry_cdr', 'joint_state_cdr', 'effectiveness_state_cdr',
                       'accel_cdr', 'vector3_cdr', 'thrust_cdr', 'wind_cdr', 'quaternion_cdr',
                       'clock_cdr')
SERIALIZED_READERS = ('odometry_from_cdr', 'odometry_view_from_cdr', 'joint_state_view_from_cdr',
                      'accel_view_from_cdr', 'vector3_view_from_cdr')
READERS = ('state_from_odometry', 'disturbance_from_accel', 'speeds_from_joint_state',
           'quaternion_from_msg', 'vector_from_msg', 'thrust_from_msg', 'from_time',
           'json_from_string')


class Profiler:
    """Exclusive wall/CPU time per ``(node, kind, key)`` frame (see the module docstring)."""

    def __init__(self) -> None:
        #: (node, kind, key) -> [calls, wall_s, cpu_s]
        self.totals: Dict[Tuple[str, str, str], List[float]] = {}
        #: open frames: [node, inner wall, inner cpu]
        self.stack: List[list] = []
        #: process CPU s (all threads) and wall s at the first and the last callback
        self.window = [None, None, None, None]

    def node(self) -> str:
        """Name of the node whose frame is innermost ('' outside any)."""
        return self.stack[-1][0] if self.stack else ''

    def call(self, node: str, kind: str, key: str, fn, *args, **kwargs):
        """Call ``fn(*args, **kwargs)`` as a frame ``(node, kind, key)``; return its result.

        The totals start at the first subscription callback (the first message
        of the run: start-up and discovery are not counted).
        """
        if kind == 'callback' and self.window[0] is None:
            self.totals.clear()
            self.window[0], self.window[2] = time.process_time(), time.perf_counter()
        frame = [node or self.node(), 0.0, 0.0]
        self.stack.append(frame)
        w0, c0 = time.perf_counter(), time.thread_time()
        try:
            return fn(*args, **kwargs)
        finally:
            dw, dc = time.perf_counter() - w0, time.thread_time() - c0
            self.stack.pop()
            tot = self.totals.setdefault((frame[0], kind, key), [0, 0.0, 0.0])
            tot[0] += 1
            tot[1] += dw - frame[1]
            tot[2] += dc - frame[2]
            if self.stack:
                self.stack[-1][1] += dw
                self.stack[-1][2] += dc
            if kind == 'callback':
                self.window[1], self.window[3] = time.process_time(), time.perf_counter()

    def entries(self) -> List[dict]:
        """Return the totals as a list of dicts."""
        return [{'node': n, 'kind': k, 'key': key, 'calls': int(c), 'wall_s': w, 'cpu_s': cpu}
                for (n, k, key), (c, w, cpu) in sorted(self.totals.items())]


PROFILER = Profiler()


class ProfiledExecutor:
    """An executor whose ``spin_once`` is a profiled frame; everything else is delegated."""

    def __init__(self, inner, process: str) -> None:
        self._inner = inner
        self._process = process

    def spin_once(self, timeout_sec=None) -> None:
        """The wrapped executor's ``spin_once``, timed as ``executor``."""
        PROFILER.call(self._process, 'executor', 'spin_once', self._inner.spin_once,
                      timeout_sec=timeout_sec)

    def __getattr__(self, name):
        return getattr(self._inner, name)


def _wrap_messages() -> None:
    for module, kind, names in ((messages, 'build', BUILDERS), (messages, 'read', READERS),
                                (serialized, 'build', SERIALIZED_BUILDERS),
                                (serialized, 'read', SERIALIZED_READERS)):
        for name in names:
            fn = getattr(module, name)

            @functools.wraps(fn)
            def timed(*args, _fn=fn, _kind=kind, _name=name, **kwargs):
                return PROFILER.call('', _kind, _name, _fn, *args, **kwargs)
            setattr(module, name, timed)


def _wrap_nodes(process: str) -> None:
    node_cls = graph_node.GraphNode
    subscribe, publish = node_cls.subscribe, node_cls.publish
    guarded_timer, run_step = node_cls.guarded_timer, node_cls.run_step
    make_executor = node_process.make_executor

    def p_subscribe(self, topic, callback, *args, **kwargs):
        name = self.get_name()

        def cb(msg, _cb=callback, _topic=topic.name):
            return PROFILER.call(name, 'callback', _topic, _cb, msg)
        return subscribe(self, topic, cb, *args, **kwargs)

    def p_publish(self, topic, msg, t_ns=None):
        return PROFILER.call(self.get_name(), 'publish', topic.name, publish, self, topic, msg,
                             t_ns)

    def p_timer(self, period_s, callback, **kwargs):
        name = self.get_name()
        key = getattr(callback, '__name__', 'timer')

        def cb(_cb=callback):
            return PROFILER.call(name, 'timer', key, _cb)
        return guarded_timer(self, period_s, cb, **kwargs)

    def p_step(self):
        return PROFILER.call(self.get_name(), 'step', 'run_step', run_step, self)

    node_cls.subscribe, node_cls.publish = p_subscribe, p_publish
    node_cls.guarded_timer, node_cls.run_step = p_timer, p_step
    node_process.make_executor = lambda kind: ProfiledExecutor(make_executor(kind), process)


def dump(folder: str, process: str) -> Path:
    """Write the profile of this process to ``folder/<process>.json``; return the path."""
    path = Path(folder) / f'{process}.json'
    path.parent.mkdir(parents=True, exist_ok=True)
    c0, c1, w0, w1 = PROFILER.window
    doc = {'process': process, 'entries': PROFILER.entries(),
           'window_cpu_s': None if c0 is None else c1 - c0,
           'window_wall_s': None if w0 is None else w1 - w0}
    tmp = path.with_suffix('.json.tmp')
    tmp.write_text(json.dumps(doc, indent=1))
    os.replace(tmp, path)
    return path


def _tf_messages() -> None:
    """Put back the live /tf built as a message (the baseline of ``frames.tf_cdr``)."""
    from aftdo_ros.nodes import frames   # rclpy messages: only for --ablate

    def tf_message(key, t_ns, values):
        return frames.TFMessage(transforms=[
            frames.transform(p, c, t_ns, values[7 * i:7 * i + 3], values[7 * i + 3:7 * i + 7])
            for i, (p, c) in enumerate(key)])
    frames.tf_cdr = tf_message


def install(process: str) -> bool:
    """Profile this process when ``$AFTDO_PROFILE_DIR`` is set; return True when it is.

    Call before the node is built (the wrappers act on the classes and on
    :mod:`aftdo_ros.messages`). The recorder is not profiled (only the graph
    nodes' classes are wrapped).
    """
    folder = os.environ.get(ENV, '')
    if not folder:
        return False
    baselines = os.environ.get(BASELINE_ENV, '').split(',')
    if 'readers' in baselines:
        serialized.FAST_READERS.clear()     # odometry deserialized by rclpy again
    elif 'odometry_message' in baselines or 'odometry_view_only' in baselines:
        odometry = serialized.FAST_READERS['nav_msgs/msg/Odometry']
        serialized.FAST_READERS.clear()     # the other streams deserialized by rclpy
        serialized.FAST_READERS['nav_msgs/msg/Odometry'] = (
            'odometry_from_cdr' if 'odometry_message' in baselines else odometry)
    if 'tf_message' in baselines:
        _tf_messages()
    for which in ('messages', 'cdr'):
        if which in baselines:
            _baseline.install(which)
            break
    _wrap_messages()
    _wrap_nodes(process)
    atexit.register(dump, folder, process)
    return True


def main(name: str) -> int:
    """The profiled entry point of graph process ``name``: :func:`install`, then
    :func:`aftdo_ros.nodes.entry.main` (the launcher's command line when profiling)."""
    install(name)
    return entry.main(name)


def command(name: str) -> list:
    """Return the argv prefix that starts graph process ``name`` through :func:`main`."""
    return [sys.executable, '-c',
            f'import sys; from aftdo_ros.bench._profile import main; sys.exit(main({name!r}))']


def load(folder: Path) -> Dict[str, dict]:
    """Return ``{process: profile}`` of every profile file in ``folder``."""
    out = {}
    for f in sorted(Path(folder).glob('*.json')):
        try:
            doc = json.loads(f.read_text())
        except (OSError, ValueError):
            continue
        out[doc.get('process', f.stem)] = doc
    return out
