"""Write a rosbag2-compatible bag directory: `<name>_<i>.mcap` files + `metadata.yaml`.

MCAP: profile `ros2`, one `ros2msg` schema per type (full text with dependencies), channels
with `cdr` encoding and `offered_qos_profiles` / `topic_type_hash` metadata, log time =
receive time, publish time = header stamp where there is one, chunked with zstd / lz4 /
no compression, message indexes and statistics. metadata.yaml (rosbag2 version 9) is written
at start, every `metadata_period_s` and at close, so a killed recorder leaves a readable bag
up to its last chunk. Split by size and/or duration.
"""

import os
import time
from dataclasses import dataclass, field
from pathlib import Path

import yaml
from mcap.writer import CompressionType, Writer

from .msgdefs import schema_text

COMPRESSION = {'none': CompressionType.NONE, 'zstd': CompressionType.ZSTD,
               'lz4': CompressionType.LZ4}
INFINITE = {'sec': 9223372036, 'nsec': 854775807}


def qos_dict(history='keep_last', depth=10, reliability='reliable',
             durability='volatile') -> dict:
    """One offered QoS profile in the rosbag2 v9 layout (all nine keys, string enums)."""
    return {'history': history, 'depth': depth, 'reliability': reliability,
            'durability': durability, 'deadline': dict(INFINITE), 'lifespan': dict(INFINITE),
            'liveliness': 'automatic', 'liveliness_lease_duration': dict(INFINITE),
            'avoid_ros_namespace_conventions': False}


@dataclass
class TopicInfo:
    """A recorded topic: type, offered QoS profiles, per-file message counts."""

    name: str
    type: str
    qos: list = field(default_factory=list)
    count: int = 0


@dataclass
class FileInfo:
    """One .mcap file of the bag."""

    path: str
    start_ns: int = 0
    end_ns: int = 0
    count: int = 0


def prepare_directory(directory: str | Path, compression: str) -> Path:
    """The bag directory, created and known to be writable and empty; ValueError naming
    `output` or `compression` otherwise."""
    if compression not in COMPRESSION:
        raise ValueError(f'compression: must be one of {sorted(COMPRESSION)}, got '
                         f'{compression!r}')
    directory = Path(directory)
    if directory.exists() and any(directory.iterdir()):
        raise ValueError(f'output: {directory} exists and is not empty')
    try:
        directory.mkdir(parents=True, exist_ok=True)
        probe = directory / '.write_test'
        probe.write_bytes(b'')
        probe.unlink()
    except OSError as err:
        raise ValueError(f'output: cannot write to {directory} ({err.strerror})') from err
    return directory


class BagWriter:
    """Context-managed bag writer (see module docstring). Not thread-safe: one caller."""

    def __init__(self, directory: str | Path, compression: str = 'zstd',
                 chunk_size_bytes: int = 256 * 1024, max_file_bytes: int = 0,
                 max_file_duration_s: float = 0.0, metadata_period_s: float = 5.0):
        self.directory = prepare_directory(directory, compression)
        self.compression = compression
        self.chunk_size = chunk_size_bytes
        self.max_file_bytes = max_file_bytes
        self.max_file_ns = int(max_file_duration_s * 1e9)
        self.metadata_period_s = metadata_period_s
        self.topics: dict[str, TopicInfo] = {}
        self.files: list[FileInfo] = []
        self._schemas: dict[str, str] = {}  # type -> schema text
        self._writer = None
        self._stream = None
        self._channel_ids: dict[str, int] = {}
        self._last_metadata = 0.0
        self._open_file()
        self.write_metadata()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    # -- files ------------------------------------------------------------------------
    def _open_file(self) -> None:
        name = f'{self.directory.name}_{len(self.files)}.mcap'
        self._stream = open(self.directory / name, 'wb')  # noqa: SIM115 - closed in _close
        self._writer = Writer(self._stream, chunk_size=self.chunk_size,
                              compression=COMPRESSION[self.compression])
        self._writer.start(profile='ros2', library='exo_teleop recorder')
        self._channel_ids = {}
        self._schema_ids: dict[str, int] = {}
        self.files.append(FileInfo(name))
        for topic in self.topics.values():
            self._register(topic)

    def _close_file(self) -> None:
        if self._writer is None:
            return
        self._writer.add_metadata('rosbag2', {'serialized_metadata': yaml.safe_dump(
            self._metadata()['rosbag2_bagfile_information'], sort_keys=False)})
        self._writer.finish()
        self._stream.close()
        self._writer = None

    def _register(self, topic: TopicInfo) -> None:
        if topic.type not in self._schema_ids:
            text = self._schemas.setdefault(topic.type, schema_text(topic.type))
            self._schema_ids[topic.type] = self._writer.register_schema(
                name=topic.type, encoding='ros2msg', data=text.encode())
        self._channel_ids[topic.name] = self._writer.register_channel(
            topic=topic.name, message_encoding='cdr', schema_id=self._schema_ids[topic.type],
            metadata={'offered_qos_profiles': yaml.safe_dump(topic.qos, sort_keys=False)
                      if topic.qos else '', 'topic_type_hash': ''})

    # -- writing ----------------------------------------------------------------------
    def add_topic(self, name: str, type_name: str, qos: list | None = None) -> None:
        """Declare a topic (its schema is read from the installed .msg files)."""
        if name in self.topics:
            return
        topic = TopicInfo(name, type_name, list(qos or [qos_dict()]))
        self.topics[name] = topic
        self._register(topic)

    def write(self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: int = 0) -> None:
        """Append one serialized (CDR) message of a declared topic."""
        current = self.files[-1]
        if current.count and self._should_split(current, log_time_ns):
            self._close_file()
            self._open_file()
            current = self.files[-1]
        self._writer.add_message(self._channel_ids[topic], log_time_ns, data,
                                 publish_time_ns or log_time_ns)
        if not current.count or log_time_ns < current.start_ns:
            current.start_ns = log_time_ns
        current.end_ns = max(current.end_ns, log_time_ns)
        current.count += 1
        self.topics[topic].count += 1
        now = time.monotonic()
        if now - self._last_metadata > self.metadata_period_s:
            self._last_metadata = now
            self.write_metadata()

    def _should_split(self, current: FileInfo, log_time_ns: int) -> bool:
        if self.max_file_ns and log_time_ns - current.start_ns >= self.max_file_ns:
            return True
        return bool(self.max_file_bytes and self._stream.tell() >= self.max_file_bytes)

    def close(self) -> None:
        """Finish the current file (summary, footer) and write the final metadata.yaml."""
        self._close_file()
        self.write_metadata()

    # -- metadata ---------------------------------------------------------------------
    def _metadata(self) -> dict:
        files = [f for f in self.files if f.count] or self.files[:1]
        start = min((f.start_ns for f in files if f.count), default=0)
        end = max((f.end_ns for f in files if f.count), default=0)
        return {'rosbag2_bagfile_information': {
            'version': 9,
            'storage_identifier': 'mcap',
            'duration': {'nanoseconds': end - start},
            'starting_time': {'nanoseconds_since_epoch': start},
            'message_count': sum(f.count for f in self.files),
            'topics_with_message_count': [
                {'topic_metadata': {'name': t.name, 'type': t.type,
                                    'serialization_format': 'cdr',
                                    'offered_qos_profiles': t.qos,
                                    'type_description_hash': ''},
                 'message_count': t.count} for t in self.topics.values()],
            'compression_format': '',
            'compression_mode': '',
            'relative_file_paths': [f.path for f in files],
            'files': [{'path': f.path, 'starting_time': {'nanoseconds_since_epoch': f.start_ns},
                       'duration': {'nanoseconds': f.end_ns - f.start_ns},
                       'message_count': f.count} for f in files],
            'custom_data': None,
            'ros_distro': os.environ.get('ROS_DISTRO', 'jazzy'),
        }}

    def write_metadata(self) -> None:
        """(Re)write metadata.yaml atomically."""
        tmp = self.directory / 'metadata.yaml.tmp'
        tmp.write_text(yaml.safe_dump(self._metadata(), sort_keys=False))
        tmp.replace(self.directory / 'metadata.yaml')
