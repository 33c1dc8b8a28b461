"""Read a bag written by `BagWriter` (or rosbag2): a directory with metadata.yaml, or .mcap.

Complete files are read through their index, then sorted by log time. A file without summary (the
recorder was killed) is scanned record by record up to its last complete chunk. Problems come
out as `BagError` with a one-line message.
"""

import struct
from pathlib import Path
from typing import NamedTuple

import yaml
from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.records import Channel, Message, Schema
from mcap.stream_reader import StreamReader


class BagError(Exception):
    """The bag cannot be read (missing, not MCAP, corrupt, empty)."""


class BagMessage(NamedTuple):
    """One message: topic, type, receive time, publish time [ns], CDR bytes (a named tuple:
    a bag of a 1 kHz session holds about ten thousand a second)."""

    topic: str
    type: str
    log_time_ns: int
    publish_time_ns: int
    data: bytes


def bag_files(path: str | Path) -> list[Path]:
    """The .mcap files of a bag directory (metadata.yaml order) or of a single file."""
    path = Path(path)
    if not path.exists():
        raise BagError(f'{path}: no such bag')
    if path.is_file():
        return [path]
    meta = path / 'metadata.yaml'
    if meta.is_file():
        try:
            info = yaml.safe_load(meta.read_text())['rosbag2_bagfile_information']
            files = [path / Path(p).name for p in info['relative_file_paths']]
        except (yaml.YAMLError, KeyError, TypeError) as err:
            raise BagError(f'{meta}: not a rosbag2 metadata file ({err})') from err
        existing = [f for f in files if f.is_file()]
        if existing:
            return existing
    files = sorted(path.glob('*.mcap'))
    if not files:
        raise BagError(f'{path}: no .mcap file in the bag')
    return files


def _indexed(file: Path, topics) -> list[BagMessage]:
    """In file order (the caller sorts by log time: a stable sort of nearly sorted chunks
    costs less than the reader's own merge, which took half the reading time)."""
    with open(file, 'rb') as f:
        reader = make_reader(f)
        return [BagMessage(c.topic, s.name if s else '', m.log_time, m.publish_time, m.data)
                for s, c, m in reader.iter_messages(topics=topics, log_time_order=False)]


def _scanned(file: Path, topics) -> list[BagMessage]:
    schemas, channels, out = {}, {}, []
    with open(file, 'rb') as f:
        try:
            for record in StreamReader(f).records:
                if isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    channels[record.id] = record
                elif isinstance(record, Message):
                    channel = channels.get(record.channel_id)
                    if channel is None or (topics and channel.topic not in topics):
                        continue
                    schema = schemas.get(channel.schema_id)
                    out.append(BagMessage(channel.topic, schema.name if schema else '',
                                          record.log_time, record.publish_time, record.data))
        except (McapError, EOFError, struct.error, ValueError):
            pass  # truncated: keep what was complete
    return out  # in file order, as _indexed: read_messages sorts once


def read_messages(path: str | Path, topics=None) -> list[BagMessage]:
    """Every message of the bag (optionally only `topics`), in receive-time order."""
    messages = []
    for file in bag_files(path):
        try:
            messages += _indexed(file, topics)
        except (McapError, EOFError, struct.error, ValueError, KeyError):
            scanned = _scanned(file, topics)
            if not scanned and file.stat().st_size < 8:
                raise BagError(f'{file}: not an MCAP file (too short)') from None
            messages += scanned
        except OSError as err:
            raise BagError(f'{file}: {err.strerror}') from err
    if not messages:
        raise BagError(f'{path}: no readable messages (corrupt or empty bag)')
    messages.sort(key=lambda m: m.log_time_ns)
    return messages
