"""BagWriter: rosbag2-compatible MCAP bags (a folder with metadata.yaml and <name>_N.mcap).

The layout follows ``docs/recording.md``: MCAP profile ``ros2``, one
``ros2msg`` schema per type (:mod:`aftdo_ros.recording.schemas`), one ``cdr``
channel per topic with metadata ``offered_qos_profiles`` and ``topic_type_hash``,
a ``rosbag2`` metadata record holding ``serialized_metadata`` (written when each
file closes), a summary with statistics and chunk indices, zstd chunk
compression by default, and ``metadata.yaml`` (version 9, storage ``mcap``)
beside the files.

Crash safety: the current chunk is closed and written out whenever ``write()``
finds that ``flush_period`` seconds (steady clock) have passed since the last
flush, so a SIGKILLed writer loses at most about that much data (plus whatever
arrives while no ``write()`` happens; long-running writers may call
:meth:`BagWriter.flush_if_due` from a timer). :mod:`aftdo_ros.recording.recover`
rebuilds a complete bag from what was flushed.

Not thread-safe: one thread must own a BagWriter (the ``mcap`` Writer is not
thread-safe either). The recorder node writes from its executor thread only.
"""
import functools
import json
import os
from pathlib import Path
import re
import time
from typing import Dict, List, Optional

from mcap.writer import CompressionType, Writer
import yaml

from aftdo_ros.core.errors import ConfigError
from aftdo_ros.recording import qos as qosmod
from aftdo_ros.recording import schemas

METADATA_VERSION = 9
# Versions BagWriter writes: 9 (Jazzy), 8 (QoS as an integer-policy YAML string, as
# Humble's and Iron's rosbag2 parse it; Jazzy reads it too).
METADATA_VERSIONS = (9, 8)
STORAGE_ID = 'mcap'
DEFAULT_CHUNK_SIZE = 768 * 1024
#: chunk compression of every bag the package writes (rosbag2's MCAP plugin offers the
#: same, ``compression: Zstd`` in its storage config); mcap, rosbags and Foxglove read it
DEFAULT_COMPRESSION = 'zstd'
_COMPRESSION = {'none': CompressionType.NONE, 'zstd': CompressionType.ZSTD,
                'lz4': CompressionType.LZ4}
# Bytes an MCAP message record plus its message-index entry adds to the payload.
_MSG_OVERHEAD = 31 + 16
_PLAIN = re.compile(r'^[A-Za-z_/.][A-Za-z0-9_/.\-]*$')
_RESERVED = {'true', 'false', 'yes', 'no', 'on', 'off', 'null', 'y', 'n', '~'}


def bag_files(bag_path: 'str | os.PathLike', use_metadata: bool = True) -> List[Path]:
    """Return the ``.mcap`` files of a bag, in order.

    Parameters
    ----------
    bag_path : str or path-like
        A bag folder (``metadata.yaml`` + one or more ``<name>_<i>.mcap`` files)
        or a bare ``.mcap`` file.
    use_metadata : bool
        Take the files ``metadata.yaml`` lists (``relative_file_paths``, those
        that exist) when it lists any; ``False`` (recovery: the metadata of a
        crashed recording may be missing or stale) or no usable list: every
        ``.mcap`` file of the folder, ordered by its split index ``_<i>``.

    Raises
    ------
    FileNotFoundError
        If the path does not exist or the folder holds no ``.mcap`` file.
    """
    path = Path(bag_path)
    if path.is_file():
        return [path]
    if not path.is_dir():
        raise FileNotFoundError(f'bag {str(path)!r} not found')
    files = []
    meta = path / 'metadata.yaml'
    if use_metadata and meta.is_file():
        try:
            doc = yaml.safe_load(meta.read_text()) or {}
            rel = doc.get('rosbag2_bagfile_information', {}).get('relative_file_paths') or []
            files = [path / r for r in rel if (path / r).is_file()]
        except Exception:  # noqa: BLE001 - a broken metadata.yaml: fall back to a glob
            files = []
    if not files:
        files = sorted(path.glob('*.mcap'), key=_split_index)
    if not files:
        raise FileNotFoundError(f'bag {str(path)!r} holds no .mcap file')
    return files


def _split_index(p: Path) -> tuple:
    head, _, tail = p.stem.rpartition('_')
    return (head, int(tail)) if tail.isdigit() else (p.stem, -1)


def yaml_scalar(value) -> str:
    """Return a YAML scalar for ``value`` as yaml-cpp would emit it (plain when safe)."""
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, int):
        return str(value)
    text = str(value)
    if text == '':
        return '""'
    if _PLAIN.match(text) and text.lower() not in _RESERVED:
        return text
    return json.dumps(text)


class _Topic:
    __slots__ = ('name', 'type_name', 'qos_yaml', 'type_hash', 'schema', 'count')

    def __init__(self, name: str, type_name: str, qos_yaml: str, type_hash: str,
                 schema: str):
        self.name = name
        self.type_name = type_name
        self.qos_yaml = qos_yaml
        self.type_hash = type_hash
        self.schema = schema
        self.count = 0


class _File:
    __slots__ = ('path', 'start', 'end', 'count')

    def __init__(self, path: str):
        self.path = path
        self.start = None
        self.end = None
        self.count = 0


@functools.lru_cache(maxsize=4096)
def _profiles(text: Optional[str]) -> tuple:
    """:func:`aftdo_ros.recording.qos.load_profiles` of ``text``, cached (read-only maps).

    A topic's offered QoS does not change once registered, and parsing it
    (PyYAML, pure Python) on every metadata render was 95 % of a bag close
    (46 parses, 0.13 s of CPU for the 23 topics of a run, rendered twice:
    the MCAP metadata record and ``metadata.yaml``), which a recorder starved
    of CPU on a loaded machine stretched to seconds of wall time.
    """
    return tuple(qosmod.load_profiles(text))


def _qos_entry(text: Optional[str], p: str, version: int) -> str:
    """The ``offered_qos_profiles`` line(s) of one topic in :func:`metadata_text`."""
    profiles = _profiles(text)
    if version < 9:   # one quoted YAML string, integer policies
        return f'{p}      offered_qos_profiles: ' + json.dumps(qosmod.dump_profiles_v8(profiles))
    qos_body = qosmod.dump_profiles(profiles, indent=len(p) + 8)
    if qos_body:
        return f'{p}      offered_qos_profiles:\n{qos_body}'
    return f'{p}      offered_qos_profiles: []'


def metadata_text(topics: List[dict], files: List[dict], custom_data: Optional[dict] = None,
                  ros_distro: str = 'jazzy', indent: int = 2,
                  version: int = METADATA_VERSION) -> str:
    """Return the body of the rosbag2 bag metadata (yaml-cpp layout, version 9).

    Parameters
    ----------
    topics : list of dict
        Each ``{name, type, offered_qos_profiles (YAML text), type_description_hash,
        message_count}``.
    files : list of dict
        Each ``{path (relative), starting_time (ns), duration (ns), message_count}``.
    custom_data : dict, optional
        Extra string key/values (``custom_data``).
    ros_distro : str
        Value of ``ros_distro``.
    indent : int
        Indentation of the body (2 inside ``rosbag2_bagfile_information``, 0 for
        the MCAP ``serialized_metadata``).
    version : int
        9 (Jazzy: ``offered_qos_profiles`` as a YAML list with policy names) or
        8 (a quoted YAML string with rmw enum integers, what Humble parses).
    """
    p = ' ' * indent
    starts = [f['starting_time'] for f in files if f['message_count']]
    ends = [f['starting_time'] + f['duration'] for f in files if f['message_count']]
    start = min(starts) if starts else 0
    duration = (max(ends) - start) if ends else 0
    total = sum(t['message_count'] for t in topics)
    out = [f'{p}version: {version}',
           f'{p}storage_identifier: {STORAGE_ID}',
           f'{p}duration:', f'{p}  nanoseconds: {duration}',
           f'{p}starting_time:', f'{p}  nanoseconds_since_epoch: {start}',
           f'{p}message_count: {total}']
    if topics:
        out.append(f'{p}topics_with_message_count:')
        for t in topics:
            out.append(f'{p}  - topic_metadata:')
            out.append(f'{p}      name: {yaml_scalar(t["name"])}')
            out.append(f'{p}      type: {yaml_scalar(t["type"])}')
            out.append(f'{p}      serialization_format: cdr')
            out.append(_qos_entry(t['offered_qos_profiles'], p, version))
            out.append(f'{p}      type_description_hash: '
                       f'{yaml_scalar(t["type_description_hash"] or "")}')
            out.append(f'{p}    message_count: {t["message_count"]}')
    else:
        out.append(f'{p}topics_with_message_count: []')
    out.append(f'{p}compression_format: ""')
    out.append(f'{p}compression_mode: ""')
    if files:
        out.append(f'{p}relative_file_paths:')
        out.extend(f'{p}  - {yaml_scalar(f["path"])}' for f in files)
        out.append(f'{p}files:')
        for f in files:
            out.append(f'{p}  - path: {yaml_scalar(f["path"])}')
            out.append(f'{p}    starting_time:')
            out.append(f'{p}      nanoseconds_since_epoch: {f["starting_time"]}')
            out.append(f'{p}    duration:')
            out.append(f'{p}      nanoseconds: {f["duration"]}')
            out.append(f'{p}    message_count: {f["message_count"]}')
    else:
        out.append(f'{p}relative_file_paths: []')
        out.append(f'{p}files: []')
    if custom_data:
        out.append(f'{p}custom_data:')
        out.extend(f'{p}  {yaml_scalar(str(k))}: {yaml_scalar(str(v))}'
                   for k, v in sorted(custom_data.items()))
    else:
        out.append(f'{p}custom_data: ~')
    out.append(f'{p}ros_distro: {yaml_scalar(ros_distro)}')
    return '\n'.join(out)


class BagWriter:
    """Write a rosbag2-compatible MCAP bag folder.

    Parameters
    ----------
    folder : str or os.PathLike
        Bag folder; created if missing, must not already hold a bag.
    chunk_size : int
        Uncompressed chunk size in bytes before a chunk is closed (rosbag2: 768 KiB).
    compression : {'zstd', 'none', 'lz4'}
        Chunk compression (default :data:`DEFAULT_COMPRESSION`, zstd).
    split_size : int, optional
        Start a new file ``<name>_<i+1>.mcap`` once the current one reaches this many
        bytes (approximate: payload bytes since the last chunk are estimated).
    split_duration : float, optional
        Start a new file once a message's log time is this many seconds after the
        current file's first message.
    flush_period : float
        Seconds (steady clock) after which ``write()`` closes and writes out the
        current chunk: bounds what a crash can lose. ``None`` disables it.
    name : str, optional
        File name stem (default: the folder's base name).
    custom_data : dict, optional
        String key/values stored as ``custom_data`` in the metadata.
    ros_distro : str, optional
        Default ``$ROS_DISTRO`` or ``'jazzy'``.
    metadata_version : {9, 8}
        9 (Jazzy's) or 8: QoS profiles as the integer-policy YAML string that
        Humble's and Iron's rosbag2 parse (in ``metadata.yaml`` and in the
        channels); everything else is the same.
    group_chunks : bool
        If True, a chunk is never closed inside a group of messages: the writer
        only closes it (once it holds ``chunk_size`` bytes) at :meth:`end_group`
        (and at ``flush_period`` flushes, :meth:`flush` and file splits). The
        offline recorder ends a group after each control tick, so a crash that
        loses the open chunk loses whole ticks only (a chunk closed mid-tick would
        leave the last recovered tick with only part of its messages).

    Notes
    -----
    Not thread-safe: call every method from one thread.
    """

    def __init__(self, folder, chunk_size: int = DEFAULT_CHUNK_SIZE,
                 compression: str = DEFAULT_COMPRESSION,
                 split_size: Optional[int] = None, split_duration: Optional[float] = None,
                 flush_period: Optional[float] = 1.0, name: Optional[str] = None,
                 custom_data: Optional[Dict[str, str]] = None,
                 ros_distro: Optional[str] = None,
                 metadata_version: int = METADATA_VERSION, group_chunks: bool = False):
        if compression not in _COMPRESSION:
            raise ConfigError(f'compression: {compression!r} is not one of none, zstd, lz4')
        if int(chunk_size) <= 0:
            raise ConfigError(f'chunk_size: must be > 0 bytes, got {chunk_size}')
        if split_size is not None and int(split_size) <= 0:
            raise ConfigError(f'split_size: must be > 0 bytes, got {split_size}')
        if split_duration is not None and float(split_duration) <= 0.0:
            raise ConfigError(f'split_duration: must be > 0 s, got {split_duration}')
        if flush_period is not None and float(flush_period) <= 0.0:
            raise ConfigError(f'flush_period: must be > 0 s, got {flush_period}')
        if int(metadata_version) not in METADATA_VERSIONS:
            raise ConfigError(f'metadata_version: {metadata_version} is not one of '
                              f'{", ".join(map(str, METADATA_VERSIONS))}')
        self.metadata_version = int(metadata_version)
        self.folder = os.path.abspath(os.fspath(folder))
        self.name = name or os.path.basename(self.folder.rstrip(os.sep))
        if os.path.isdir(self.folder):
            existing = [f for f in os.listdir(self.folder)
                        if f == 'metadata.yaml' or f.endswith('.mcap')]
            if existing:
                raise FileExistsError(f'bag folder {self.folder} already holds a bag '
                                      f'({existing[0]})')
        os.makedirs(self.folder, exist_ok=True)
        self.chunk_size = int(chunk_size)
        self.group_chunks = bool(group_chunks)
        self.compression = compression
        self.split_size = int(split_size) if split_size is not None else None
        self.split_duration_ns = (int(float(split_duration) * 1e9)
                                  if split_duration is not None else None)
        self.flush_period = float(flush_period) if flush_period is not None else None
        self.custom_data = dict(custom_data or {})
        self.ros_distro = ros_distro or os.environ.get('ROS_DISTRO') or 'jazzy'
        self._topics: Dict[str, _Topic] = {}
        self._files: List[_File] = []
        self._writer: Optional[Writer] = None
        self._fh = None
        self._channels: Dict[str, int] = {}
        self._schemas: Dict[str, int] = {}
        self._seq: Dict[int, int] = {}
        self._last_flush = time.monotonic()
        self._last_pos = 0
        self._pending = 0
        self._closed = False
        self._open_file()

    # ------------------------------------------------------------------ files
    @property
    def paths(self) -> List[str]:
        """Absolute paths of the ``.mcap`` files written so far."""
        return [os.path.join(self.folder, f.path) for f in self._files]

    @property
    def closed(self) -> bool:
        """True once :meth:`close` has run."""
        return self._closed

    def _open_file(self) -> None:
        rel = f'{self.name}_{len(self._files)}.mcap'
        self._fh = open(os.path.join(self.folder, rel), 'wb')
        # group_chunks: the mcap Writer never closes a chunk by itself (end_group does)
        self._writer = Writer(self._fh,
                              chunk_size=(1 << 62) if self.group_chunks else self.chunk_size,
                              compression=_COMPRESSION[self.compression])
        self._writer.start(profile='ros2', library='aftdo_ros')
        self._files.append(_File(rel))
        self._channels = {}
        self._schemas = {}
        self._seq = {}
        self._last_pos = 0
        self._pending = 0
        for topic in self._topics.values():
            self._register(topic)

    def _close_file(self) -> None:
        # one 'rosbag2' metadata record per file, at its close, as rosbag2's MCAP plugin
        # writes it (update_metadata before the file closes); a file cut by a crash has
        # none, and recovery rebuilds the metadata from the channels
        self._write_metadata_record()
        self._writer.finish()
        self._fh.close()
        self._writer = None
        self._fh = None

    def _write_metadata_record(self) -> None:
        self._writer.add_metadata('rosbag2', {
            'serialized_metadata': metadata_text(self._topic_dicts(), self._file_dicts(),
                                                 self.custom_data, self.ros_distro, indent=0,
                                                 version=self.metadata_version),
            'ROS_DISTRO': self.ros_distro})

    def _register(self, topic: _Topic) -> None:
        sid = self._schemas.get(topic.type_name)
        if sid is None:
            sid = self._writer.register_schema(
                name=topic.type_name, encoding='ros2msg',
                data=topic.schema.encode('utf-8'))
            self._schemas[topic.type_name] = sid
        cid = self._writer.register_channel(
            topic=topic.name, message_encoding='cdr', schema_id=sid,
            metadata={'offered_qos_profiles': (
                          topic.qos_yaml if self.metadata_version >= 9 else
                          qosmod.dump_profiles_v8(_profiles(topic.qos_yaml))),
                      'topic_type_hash': topic.type_hash or ''})
        self._channels[topic.name] = cid
        self._seq[cid] = 0

    # ------------------------------------------------------------------ API
    def add_topic(self, name: str, type_name: str, offered_qos_yaml: Optional[str] = None,
                  type_hash: Optional[str] = None, schema_text: Optional[str] = None) -> None:
        """Declare a topic (once; adding it again with the same type is a no-op).

        Parameters
        ----------
        name : str
            Topic name, e.g. ``'/uav1/sim/odom'``.
        type_name : str
            ``'pkg/msg/Type'``; its ``.msg`` files must be installed.
        offered_qos_yaml : str, optional
            The publishers' offered QoS as rosbag2 YAML (:mod:`aftdo_ros.recording.qos`);
            None or '' for none. Stored canonicalised, identical in the channel and
            in ``metadata.yaml``.
        type_hash : str, optional
            ``RIHS01_...``; default from the installed type description.
        schema_text : str, optional
            The ros2msg schema text; default built from the installed ``.msg`` files
            (given by bag recovery to keep a bag's original definitions). The first
            schema given for a type is used for all its topics.

        Raises
        ------
        ConfigError
            Unknown type, bad QoS YAML, or the topic already added with another type.
        """
        self._check_open()
        pkg, typ = schemas.split_type_name(type_name)
        type_name = f'{pkg}/msg/{typ}'
        old = self._topics.get(name)
        if old is not None:
            if old.type_name != type_name:
                raise ConfigError(f'topic: {name!r} already added with type {old.type_name}, '
                                  f'not {type_name}')
            return
        if schema_text is None:
            schema_text = next((t.schema for t in self._topics.values()
                                if t.type_name == type_name), None)
        if schema_text is None:
            schema_text = schemas.schema_text(type_name)  # ConfigError if not installed
        if type_hash is None:
            type_hash = next((t.type_hash for t in self._topics.values()
                              if t.type_name == type_name), None)
        if type_hash is None:
            type_hash = schemas.type_hash(type_name) or ''
        topic = _Topic(name, type_name, qosmod.normalise_yaml(offered_qos_yaml),
                       type_hash, schema_text)
        self._topics[name] = topic
        self._register(topic)

    def has_topic(self, name: str) -> bool:
        """True if ``name`` was added."""
        return name in self._topics

    def write(self, topic: str, cdr: bytes, log_time_ns: int,
              publish_time_ns: Optional[int] = None) -> None:
        """Append one serialized message.

        Parameters
        ----------
        topic : str
            A topic added with :meth:`add_topic`.
        cdr : bytes
            The CDR-serialized message (as ``rclpy.serialization.serialize_message``
            or a ``raw=True`` subscription gives it).
        log_time_ns : int
            Receive (log) time, ns (sim time when the graph runs on sim time).
        publish_time_ns : int, optional
            Publisher's source time, ns; default ``log_time_ns``.
        """
        try:
            cid = self._channels[topic]
        except KeyError:
            self._check_open()
            raise ConfigError(f'topic: {topic!r} was not added with add_topic()') from None
        log_time_ns = int(log_time_ns)
        if publish_time_ns is None:
            publish_time_ns = log_time_ns
        f = self._files[-1]
        if f.count and (
                (self.split_duration_ns is not None
                 and log_time_ns - f.start >= self.split_duration_ns)
                or (self.split_size is not None
                    and self._file_size() >= self.split_size)):
            self._close_file()
            self._open_file()
            f = self._files[-1]
            cid = self._channels[topic]
        seq = self._seq[cid] = self._seq[cid] + 1
        self._writer.add_message(cid, log_time_ns, cdr, int(publish_time_ns), seq)
        self._pending += len(cdr) + _MSG_OVERHEAD
        if f.count == 0:
            f.start = f.end = log_time_ns
        elif log_time_ns < f.start:
            f.start = log_time_ns
        elif log_time_ns > f.end:
            f.end = log_time_ns
        f.count += 1
        self._topics[topic].count += 1
        if self.flush_period is not None:
            now = time.monotonic()
            if now - self._last_flush >= self.flush_period:
                self._flush(now)

    def _file_size(self) -> int:
        pos = self._fh.tell()
        if pos != self._last_pos:  # a chunk went out: pending bytes are in the file now
            self._last_pos = pos
            self._pending = 0
        return pos + self._pending

    def _flush(self, now: float) -> None:
        self._writer.flush()
        self._last_flush = now
        self._last_pos = self._fh.tell()
        self._pending = 0

    def flush(self) -> None:
        """Close the current chunk and write everything buffered to the OS."""
        self._check_open()
        self._flush(time.monotonic())

    def split(self) -> None:
        """Close the current ``.mcap`` file and continue in the next one (if it holds any)."""
        self._check_open()
        if self._files[-1].count:
            self._close_file()
            self._open_file()

    def end_group(self) -> bool:
        """End a group of messages (``group_chunks``): close the current chunk if it
        holds ``chunk_size`` bytes or more; return True if it did."""
        self._check_open()
        if self.group_chunks and self._pending >= self.chunk_size:
            self._flush(time.monotonic())
            return True
        return False

    def flush_if_due(self) -> bool:
        """Flush if ``flush_period`` has passed since the last flush; return True if it did."""
        if self._closed or self.flush_period is None:
            return False
        now = time.monotonic()
        if now - self._last_flush >= self.flush_period:
            self._flush(now)
            return True
        return False

    def message_counts(self) -> Dict[str, int]:
        """Messages written per topic so far."""
        return {t.name: t.count for t in self._topics.values()}

    @property
    def message_count(self) -> int:
        """Messages written so far (all topics)."""
        return sum(t.count for t in self._topics.values())

    def close(self) -> None:
        """Finish the current file (summary, statistics, indices) and write metadata.yaml.

        Idempotent.
        """
        if self._closed:
            return
        self._closed = True
        try:
            self._close_file()
        finally:
            self._write_metadata_yaml()

    def __enter__(self) -> 'BagWriter':
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __del__(self):
        # Last resort only; call close() explicitly.
        try:
            if not self._closed and self._writer is not None:
                self.close()
        except Exception:
            pass

    # ------------------------------------------------------------------ metadata
    def _check_open(self) -> None:
        if self._closed:
            raise ValueError(f'BagWriter for {self.folder} is closed')

    def _topic_dicts(self) -> List[dict]:
        return [{'name': t.name, 'type': t.type_name, 'offered_qos_profiles': t.qos_yaml,
                 'type_description_hash': t.type_hash, 'message_count': t.count}
                for t in self._topics.values()]

    def _file_dicts(self) -> List[dict]:
        return [{'path': f.path, 'starting_time': f.start or 0,
                 'duration': (f.end - f.start) if f.count else 0,
                 'message_count': f.count} for f in self._files]

    def metadata_yaml(self) -> str:
        """Return the ``metadata.yaml`` text for the bag as written so far."""
        body = metadata_text(self._topic_dicts(), self._file_dicts(), self.custom_data,
                             self.ros_distro, indent=2, version=self.metadata_version)
        return f'rosbag2_bagfile_information:\n{body}\n'

    def _write_metadata_yaml(self) -> None:
        path = os.path.join(self.folder, 'metadata.yaml')
        tmp = path + '.tmp'
        with open(tmp, 'w', encoding='utf-8') as fh:
            fh.write(self.metadata_yaml())
        os.replace(tmp, path)
