"""Recover a truncated bag (a SIGKILLed or crashed writer) into a complete, indexed bag.

A writer killed mid-run leaves MCAP files without summary (indexed readers then
fail), perhaps a partial last chunk, and perhaps no ``metadata.yaml``. Recovery
reads every file of the bag sequentially (``mcap.stream_reader.StreamReader``),
keeps every schema, channel and message in each complete, CRC-valid chunk (and
any message written outside chunks), stops at the first truncated or corrupt
record of each file, and rewrites everything through
:class:`aftdo_ros.recording.bag.BagWriter` into one file with summary, statistics
and ``metadata.yaml``. The bag's own schema text, QoS and type hashes are kept.
"""
import os
import shutil
from typing import Dict, List, Optional

from mcap.records import Channel, Chunk, Footer, Message, Schema
from mcap.stream_reader import StreamReader, breakup_chunk

from aftdo_ros.recording.bag import bag_files, BagWriter, DEFAULT_COMPRESSION


class RecoveryReport:
    """What :func:`recover_bag` found and wrote.

    Attributes
    ----------
    out : str
        The recovered bag folder.
    files : list of str
        Input ``.mcap`` files read, in order.
    complete_inputs : list of bool
        Per input file, whether it already ended with a footer.
    counts : dict
        Messages recovered per topic.
    dropped_bytes : int
        Bytes at the ends of the input files that could not be used.
    """

    def __init__(self, out: str):
        self.out = out
        self.files: List[str] = []
        self.complete_inputs: List[bool] = []
        self.counts: Dict[str, int] = {}
        self.dropped_bytes = 0

    @property
    def message_count(self) -> int:
        """Messages recovered in total."""
        return sum(self.counts.values())


def is_complete(path: str) -> bool:
    """True if an ``.mcap`` file ends with a footer and the closing magic."""
    size = os.path.getsize(path)
    if size < 8 + 37 + 8:
        return False
    with open(path, 'rb') as fh:
        fh.seek(size - 8)
        if fh.read(8) != b'\x89MCAP0\r\n':
            return False
        fh.seek(size - 8 - 29)
        return fh.read(1) == b'\x02'  # footer opcode


class _Copier:
    """Feeds records of one or more input files into a BagWriter."""

    def __init__(self, writer: BagWriter, report: RecoveryReport):
        self.writer = writer
        self.report = report
        self.schemas: Dict[int, Schema] = {}
        self.channels: Dict[int, str] = {}

    def record(self, rec) -> None:
        if isinstance(rec, Schema):
            self.schemas[rec.id] = rec
        elif isinstance(rec, Channel):
            self._channel(rec)
        elif isinstance(rec, Message):
            topic = self.channels.get(rec.channel_id)
            if topic is None:
                return  # message of a channel never declared: unusable
            self.writer.write(topic, rec.data, rec.log_time, rec.publish_time)
            self.report.counts[topic] = self.report.counts.get(topic, 0) + 1

    def _channel(self, rec: Channel) -> None:
        schema = self.schemas.get(rec.schema_id)
        if schema is None or rec.message_encoding != 'cdr':
            return
        self.channels[rec.id] = rec.topic
        if not self.writer.has_topic(rec.topic):
            self.writer.add_topic(
                rec.topic, schema.name, rec.metadata.get('offered_qos_profiles') or None,
                type_hash=rec.metadata.get('topic_type_hash') or None,
                schema_text=schema.data.decode('utf-8'))
            self.report.counts.setdefault(rec.topic, 0)

    def copy_file(self, path: str) -> None:
        """Copy every usable record of one file; stop at the first broken one."""
        self.schemas = {}
        self.channels = {}
        size = os.path.getsize(path)
        used = 0
        with open(path, 'rb') as fh:
            reader = StreamReader(fh, emit_chunks=True, record_size_limit=size)
            try:
                for rec in reader.records:
                    if isinstance(rec, Chunk):
                        inner = breakup_chunk(rec, validate_crc=True)
                        for r in inner:
                            self.record(r)
                    elif isinstance(rec, Footer):
                        used = size
                        break
                    else:
                        self.record(rec)
                    used = fh.tell()
            except Exception:  # truncated or corrupt tail: keep what came before
                pass
        self.report.dropped_bytes += max(size - used, 0)


def recover_bag(bag: str, out: Optional[str] = None, keep_backup: bool = True,
                compression: str = DEFAULT_COMPRESSION,
                metadata_version: int = 9) -> RecoveryReport:
    """Rewrite a (possibly truncated) bag into a complete, indexed bag.

    Parameters
    ----------
    bag : str
        Bag folder (or a single ``.mcap`` file).
    out : str, optional
        Output bag folder (must not hold a bag). Default: recover in place, the
        original files kept as ``<file>.truncated`` when ``keep_backup``.
    keep_backup : bool
        In-place only: keep the original files renamed, else delete them.
    compression : {'zstd', 'none', 'lz4'}
        Chunk compression of the output (default zstd).
    metadata_version : {9, 8}
        rosbag2 metadata version of the output (8: readable by Humble's
        ``ros2 bag``; :class:`aftdo_ros.recording.bag.BagWriter`).

    Returns
    -------
    RecoveryReport
    """
    files = [str(f.resolve()) for f in bag_files(bag, use_metadata=False)]
    folder = bag if os.path.isdir(bag) else os.path.dirname(os.path.abspath(bag))
    folder = os.path.abspath(folder)
    in_place = out is None
    name = os.path.basename(folder.rstrip(os.sep))
    target = os.path.abspath(folder + '.recovering') if in_place else os.path.abspath(out)
    if in_place and os.path.exists(target):
        shutil.rmtree(target)
    report = RecoveryReport(folder if in_place else target)
    writer = BagWriter(target, compression=compression, flush_period=None,
                       name=name if in_place else None, metadata_version=metadata_version)
    copier = _Copier(writer, report)
    try:
        for path in files:
            report.files.append(path)
            report.complete_inputs.append(is_complete(path))
            copier.copy_file(path)
    finally:
        writer.close()
    if in_place:
        for path in files:
            if keep_backup:
                os.replace(path, path + '.truncated')
            else:
                os.remove(path)
        meta = os.path.join(folder, 'metadata.yaml')
        if os.path.exists(meta):
            if keep_backup:
                os.replace(meta, meta + '.truncated')
            else:
                os.remove(meta)
        for entry in os.listdir(target):
            os.replace(os.path.join(target, entry), os.path.join(folder, entry))
        os.rmdir(target)
    return report
