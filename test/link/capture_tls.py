"""Capture every TCP segment on this network namespace's non-loopback interfaces until
SIGTERM; write each connection's two byte streams (reassembled by sequence number) to
OUT/<n>.bin with OUT/flows.json naming them. Run as root (AF_PACKET), started before the
connections it is to see. Usage: capture_tls.py OUT"""

import json
import signal
import socket
import struct
import sys
from pathlib import Path

ETH_P_ALL = 0x0003
TLS_TYPES = (20, 21, 22, 23)  # change_cipher_spec, alert, handshake, application_data
PACKET_OUTGOING = 4


def tcp_segment(frame: bytes):
    """(flow, seq, syn, payload) of an Ethernet/IPv4/TCP frame, else None."""
    if len(frame) < 34 or frame[12:14] != b'\x08\x00':
        return None
    ip = frame[14:]
    ihl = (ip[0] & 0x0F) * 4
    if ip[9] != 6:
        return None
    total = struct.unpack('!H', ip[2:4])[0]
    src, dst = socket.inet_ntoa(ip[12:16]), socket.inet_ntoa(ip[16:20])
    tcp = ip[ihl:total]
    sport, dport, seq = struct.unpack('!HHI', tcp[:8])
    offset = (tcp[12] >> 4) * 4
    syn = bool(tcp[13] & 0x02)
    return (src, sport, dst, dport), seq, syn, bytes(tcp[offset:])


def tls_records_only(stream: bytes, holes: list | None = None) -> tuple[bool, int]:
    """Whether the stream is a sequence of TLS records (a partial last one allowed: the
    capture ends mid-stream), and how many it holds. `holes`: [start, end) byte ranges the
    capture missed; parsing stops at the first record header inside one (it cannot be
    found again without guessing), and what was parsed up to there counts."""
    i = n = 0
    holes = sorted(holes or [])
    while i + 5 <= len(stream):
        if any(start < i + 5 and i < end for start, end in holes):
            return True, n
        kind, major, length = stream[i], stream[i + 1], struct.unpack('!H', stream[i + 3:i + 5])[0]
        if kind not in TLS_TYPES or major != 3 or length > 2**14 + 2048:
            return False, n
        i += 5 + length
        n += 1
    return True, n


def main() -> int:
    out = Path(sys.argv[1])
    out.mkdir(parents=True, exist_ok=True)
    socks = []
    for _, name in socket.if_nameindex():
        if name == 'lo':
            continue
        s = socket.socket(socket.AF_PACKET, socket.SOCK_RAW, socket.htons(ETH_P_ALL))
        s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 64 << 20)
        s.bind((name, 0))
        s.setblocking(False)
        socks.append(s)
    stop = []
    signal.signal(signal.SIGTERM, lambda *a: stop.append(1))
    flows = {}  # (src, sport, dst, dport) -> {'isn': int|None, 'segments': {seq: bytes}}
    sys.stdout.write('capture: ready\n')
    sys.stdout.flush()
    seen = set()
    import select
    while not stop:
        try:
            ready, _, _ = select.select(socks, [], [], 0.05)
        except InterruptedError:
            continue
        for s in ready:
            try:
                frame = s.recv(65535)
            except (BlockingIOError, InterruptedError):
                continue
            seg = tcp_segment(frame)
            if seg is None:
                continue
            flow, seq, syn, payload = seg
            key = (flow, seq, len(payload), syn)
            if key in seen:  # a veth shows a frame once per direction it is seen in
                continue
            seen.add(key)
            entry = flows.setdefault(flow, {'isn': None, 'segments': {}})
            if syn:
                entry['isn'] = seq
            if payload:
                entry['segments'][seq] = payload
    index = []
    for n, (flow, entry) in enumerate(flows.items()):
        if not entry['segments']:
            continue
        start = (entry['isn'] + 1) if entry['isn'] is not None else min(entry['segments'])
        stream, holes, covered = bytearray(), [], 0
        for seq in sorted(entry['segments'], key=lambda s: (s - start) % 2**32):
            at = (seq - start) % 2**32
            data = entry['segments'][seq]
            if at > covered:
                holes.append([covered, at])
            if at + len(data) > len(stream):
                stream.extend(b'\0' * (at + len(data) - len(stream)))
            stream[at:at + len(data)] = data
            covered = max(covered, at + len(data))
        (out / f'{n}.bin').write_bytes(bytes(stream))
        index.append({'file': f'{n}.bin', 'flow': list(flow), 'from_syn': entry['isn'] is not None,
                      'bytes': len(stream), 'holes': holes,
                      'missed': sum(end - begin for begin, end in holes)})
    (out / 'flows.json').write_text(json.dumps(index))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
