"""Send a pcap's VLP-16 packets as UDP to 127.0.0.1 like a sensor would (a separate process).

usage: velodyne_udp_sender.py PCAP DATA_PORT POSITION_PORT BURSTS PAUSE_S

Each burst sends every packet at the recorded pace with its timestamp rewritten to the
microseconds past the hour of the host clock at sending (a sensor synchronised to the host,
as the simulator is); bursts are separated by PAUSE_S of silence.
"""

import socket
import struct
import sys
import time

from ros_cw_safety.velodyne.sources import KIND_DATA, read_pcap


def main() -> None:
    path, port, pos_port, bursts, pause = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), \
        int(sys.argv[4]), float(sys.argv[5])
    pkts = list(read_pcap(path))
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    for burst in range(bursts):
        if burst:
            time.sleep(pause)
        t0 = pkts[0].stamp_ns
        wall0 = time.monotonic_ns()
        for p in pkts:
            wait = (wall0 + (p.stamp_ns - t0) - time.monotonic_ns()) * 1e-9
            if wait > 0:
                time.sleep(wait)
            data = bytearray(p.payload)
            us = (time.time_ns() // 1000) % 3_600_000_000
            if p.kind == KIND_DATA:
                struct.pack_into('<I', data, 1200, us)
                sock.sendto(bytes(data), ('127.0.0.1', port))
            else:
                struct.pack_into('<I', data, 198, us)
                sock.sendto(bytes(data), ('127.0.0.1', pos_port))
        print(f'burst {burst} sent {len(pkts)} packets', flush=True)


if __name__ == '__main__':
    main()
