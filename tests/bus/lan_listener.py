"""A stock python-can udp_multicast listener, as any host on a LAN would run one.

`python lan_listener.py PORT` joins 239.74.163.2 the way python-can does (on the default
interface), prints "ready", counts every frame until its standard input closes, then prints
the count. It uses nothing of hevhil's: it stands for a neighbour on the link.
"""

from __future__ import annotations

import select
import sys

import can


def main(port: int) -> None:
    with can.Bus(interface="udp_multicast", channel="239.74.163.2", port=port,
                 hop_limit=1) as bus:
        print("ready", flush=True)
        count = 0
        while True:
            if bus.recv(timeout=0.05) is not None:
                count += 1
            elif select.select([sys.stdin], [], [], 0)[0] and not sys.stdin.read(1):
                break  # stdin closed and nothing left in flight: the test is done sending
        print(count, flush=True)


if __name__ == "__main__":
    main(int(sys.argv[1]))
