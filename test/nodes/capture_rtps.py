"""Capture every frame sent on the non-loopback interfaces of this network namespace for
DURATION seconds; print JSON: frames out, RTPS frames out (DDS's magic), probe frames seen.
Before and after, one UDP datagram with the probe marker is sent to PEER, to prove the
capture sees what leaves. Run as root (AF_PACKET). Usage: capture_rtps.py DURATION PEER"""

import json
import socket
import sys
import time

ETH_P_ALL = 0x0003
PACKET_OUTGOING = 4
PROBE = b'RTPS-capture-probe'


def main() -> int:
    duration_s, peer = float(sys.argv[1]), sys.argv[2]
    names = [n for _, n in socket.if_nameindex() if n != 'lo']
    socks = []
    for name in names:
        s = socket.socket(socket.AF_PACKET, socket.SOCK_RAW, socket.htons(ETH_P_ALL))
        s.bind((name, 0))
        s.setblocking(False)
        socks.append(s)
    counts = {'interfaces': names, 'out': 0, 'rtps_out': 0, 'probes': 0}
    probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)

    def send_probe():
        probe.sendto(PROBE, (peer, 9))

    send_probe()
    end = time.monotonic() + duration_s
    sent_last = False
    while True:
        if not sent_last and time.monotonic() > end:
            send_probe()
            sent_last = True
            end = time.monotonic() + 0.5
        elif sent_last and time.monotonic() > end:
            break
        for s in socks:
            while True:
                try:
                    frame, addr = s.recvfrom(65535)
                except BlockingIOError:
                    break
                if addr[2] != PACKET_OUTGOING:
                    continue
                counts['out'] += 1
                if PROBE in frame:
                    counts['probes'] += 1
                elif b'RTPS' in frame:
                    counts['rtps_out'] += 1
        time.sleep(0.002)
    sys.stdout.write(json.dumps(counts) + "\n")
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
