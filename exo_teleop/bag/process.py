"""A BagWriter in a child process of its own, fed over a pipe.

The recording process (the real-time loop's, with the in-process recorder) pays one frame
header per message and one write per batch; the MCAP work (records, indexes, compression,
metadata) runs on the child's interpreter. In the same process that work held the loop's
GIL for about a millisecond every 10 ms batch, and the loop, which must take turns with a
thread that wants the GIL, lost about 100 cycles a second (docs/node-graph.md, "The recorded
teleoperation session").

Frames on the pipe (little endian):
- topic:   b'T', u32 length, JSON {"name", "type", "qos"}
- message: b'M', u16 topic index (in the order of the T frames), u32 length, i64 log time
  [ns], i64 publish time [ns], the CDR bytes.
End of file closes the bag: the child finishes it (last chunk, summary, footer,
metadata.yaml), prints one JSON line {"messages": N, "truncated": bool} and exits 0. A parent
that dies, however it dies, closes the pipe too (nothing else holds its write end), so the
bag is finished then as well and the child exits: no signal is needed, and none is wanted
(a child killed with its parent would leave the bag unfinished). A frame cut off by that
death is dropped and reported as truncated. The child runs in a process group of its own,
so a Ctrl-C in the terminal reaches only the parent, which closes the pipe.
"""

import fcntl
import json
import os
import struct
import subprocess
import sys
from pathlib import Path

from .writer import BagWriter, prepare_directory

TOPIC, MESSAGE = b'T', b'M'
_TOPIC_HEADER = struct.Struct('<cI')
_MESSAGE_HEADER = struct.Struct('<cHIqq')
PIPE_BYTES = 1 << 20  # asked for (Linux caps it at /proc/sys/fs/pipe-max-size, 1 MiB)
CLOSE_TIMEOUT_S = 30.0


class BagError(RuntimeError):
    """The writer process is gone or failed (its stderr, in the caller's log, says why)."""


class BagProcess:
    """BagWriter's add_topic / write / close, run by a child process (module docstring).
    `write` only queues; `flush` sends what was queued. Not thread-safe: one caller."""

    def __init__(self, directory: str | Path, compression: str = 'zstd',
                 chunk_size_bytes: int = 256 * 1024, max_file_bytes: int = 0,
                 max_file_duration_s: float = 0.0):
        self.directory = prepare_directory(directory, compression)  # ValueError here
        settings = {'directory': str(self.directory), 'compression': compression,
                    'chunk_size_bytes': chunk_size_bytes, 'max_file_bytes': max_file_bytes,
                    'max_file_duration_s': max_file_duration_s}
        self._child = subprocess.Popen(
            [sys.executable, '-m', 'exo_teleop.bag.process', json.dumps(settings)],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, process_group=0)
        self.pid = self._child.pid
        self._fd = self._child.stdin.fileno()
        try:
            fcntl.fcntl(self._fd, fcntl.F_SETPIPE_SZ, PIPE_BYTES)
        except (OSError, AttributeError):
            pass  # the default 64 KiB: the writer thread only blocks sooner
        self._index = {}  # topic -> its index on the pipe
        self._parts = []
        self.queued = 0  # messages given to write()
        self.delivered = 0  # messages written to the pipe

    def add_topic(self, name: str, type_name: str, qos: list | None = None) -> None:
        if name in self._index:
            return
        if len(self._index) >= 0xFFFF:
            raise BagError('more than 65535 topics')
        self._index[name] = len(self._index)
        body = json.dumps({'name': name, 'type': type_name, 'qos': qos}).encode()
        self._parts += (_TOPIC_HEADER.pack(TOPIC, len(body)), body)

    def write(self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: int = 0) -> None:
        """Queue one message of a declared topic (sent at the next flush)."""
        self._parts += (_MESSAGE_HEADER.pack(MESSAGE, self._index[topic], len(data),
                                             log_time_ns, publish_time_ns or log_time_ns),
                        data)
        self.queued += 1

    def flush(self) -> None:
        """Send everything queued (blocks, without the GIL, while the pipe is full)."""
        if not self._parts:
            return
        view = memoryview(b''.join(self._parts))
        self._parts.clear()
        try:
            while view:
                view = view[os.write(self._fd, view):]
            self.delivered = self.queued
        except OSError as err:  # EPIPE: the child is gone
            raise BagError(f'bag writer process {self.pid} gone ({err.strerror}; exit code '
                           f'{self._child.poll()})') from err

    def kill(self) -> None:
        """End the child at once (SIGKILL): the bag is left unfinished."""
        self._child.kill()
        self._child.wait()

    def close(self) -> dict:
        """Send the rest, end the pipe, wait for the child to finish the bag; its summary."""
        try:
            self.flush()
        finally:
            try:  # closes the pipe (the child's end of file), then waits
                out, _ = self._child.communicate(timeout=CLOSE_TIMEOUT_S)
            except subprocess.TimeoutExpired as err:
                self._child.kill()
                self._child.wait()
                raise BagError(f'bag writer process {self.pid} did not finish within '
                               f'{CLOSE_TIMEOUT_S:.0f} s: killed') from err
        if self._child.returncode != 0:
            raise BagError(f'bag writer process {self.pid} failed (exit code '
                           f'{self._child.returncode})')
        return json.loads(out.decode().strip().splitlines()[-1])


def _read_exactly(stream, n: int) -> bytes | None:
    data = stream.read(n)
    return data if len(data) == n else None


def serve(stream, settings: dict) -> dict:
    """Write the frames of `stream` into a bag until end of file; the summary."""
    names, messages, truncated = [], 0, False
    with BagWriter(settings['directory'], settings['compression'],
                   settings['chunk_size_bytes'], settings['max_file_bytes'],
                   settings['max_file_duration_s']) as bag:
        while True:
            kind = stream.read(1)
            if not kind:
                break
            if kind == TOPIC:
                head = _read_exactly(stream, _TOPIC_HEADER.size - 1)
                body = head and _read_exactly(stream, struct.unpack('<I', head)[0])
                if body is None:
                    truncated = True
                    break
                topic = json.loads(body)
                bag.add_topic(topic['name'], topic['type'], topic['qos'])
                names.append(topic['name'])
                continue
            head = _read_exactly(stream, _MESSAGE_HEADER.size - 1)
            if kind != MESSAGE or head is None:
                truncated = True
                break
            index, length, log_ns, publish_ns = struct.unpack('<HIqq', head)
            data = _read_exactly(stream, length)
            if data is None:
                truncated = True
                break
            bag.write(names[index], data, log_ns, publish_ns)
            messages += 1
    return {'messages': messages, 'truncated': truncated}


def main(argv=None) -> int:
    settings = json.loads((sys.argv[1:] if argv is None else argv)[0])
    summary = serve(sys.stdin.buffer, settings)
    try:
        sys.stdout.write(json.dumps(summary) + '\n')
        sys.stdout.flush()
    except BrokenPipeError:  # the parent is gone: the bag is what it gets
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
