"""The one bus factory: python-can's own flags, resolved in one place and described.

Every node and command takes python-can's bus flags (`can.cli.add_bus_arguments`:
--interface, --channel, --bitrate, --bus-kwargs ...). Resolution, in this order and nowhere
else: the flag, then the CAN_INTERFACE / CAN_CHANNEL environment, then the default:

- socketcan on `vcan0` when that interface exists (/sys/class/net/vcan0);
- otherwise udp_multicast on the IPv4 group 239.74.163.2 (python-can's IPv4 default, reachable
  on Docker's IPv4 networks) and python-can's default port 43113, with TTL 1, on the loopback
  interface: no frame leaves the host (`hevhil.canio.multicast_scope`). A LAN or a container bridge
  is asked for with `--bus-kwargs interface=ADDRESS|NAME` or HEVHIL_MULTICAST_INTERFACE.
  Parallel runs on one host are isolated by port, not by group (Linux delivers by port):
  pass `--bus-kwargs port=N`.

A node's receive filters are exact standard IDs. SocketCAN applies them in the kernel; on
udp_multicast `hevhil.canio.udp_filter` does the same with a socket filter, so a flood on a foreign
ID never wakes a node.

`open_bus` returns the bus and a one-line description of what was resolved, which the nodes
print at start-up. A bus that cannot be opened is a one-line `BusError`.
"""

from __future__ import annotations

import argparse
import errno
import importlib
import inspect
import os
import socket
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import can
import can.cli
import can.interfaces

from hevhil.canio import multicast_scope, udp_filter
from hevhil.errors import BusError

VCAN = "vcan0"
MULTICAST_GROUP = "239.74.163.2"
MULTICAST_PORT = 43113  # python-can's udp_multicast default
MULTICAST_INTERFACE = "multicast_interface"  # hevhil's key: python-can's bus has none
STANDARD_MASK = 0x7FF
_VCAN_SYSFS = Path("/sys/class/net") / VCAN
RECEIVE_BUFFER = 8 * 1024 * 1024  # bytes: seconds of a busy bus (see deepen_receive_buffer)
SO_RCVBUFFORCE = getattr(socket, "SO_RCVBUFFORCE", 33)  # Linux's value; Python may not name it


def vcan_present() -> bool:
    """Whether this host has the vcan0 interface (the default bus is then socketcan)."""
    return _VCAN_SYSFS.exists()


def add_bus_arguments(parser: argparse.ArgumentParser) -> None:
    """python-can's bus flags, identical for every hevhil process."""
    can.cli.add_bus_arguments(parser)


def resolve(namespace: argparse.Namespace) -> dict[str, Any]:
    """The keyword arguments for `can.Bus`: flags, then environment, then the default."""
    interface = getattr(namespace, "interface", None) or os.environ.get("CAN_INTERFACE")
    channel = getattr(namespace, "channel", None) or os.environ.get("CAN_CHANNEL")
    if not interface:
        interface = "socketcan" if vcan_present() else "udp_multicast"
    if not channel:
        channel = {"socketcan": VCAN, "udp_multicast": MULTICAST_GROUP}.get(interface)
    config: dict[str, Any] = {"interface": interface, "channel": channel}
    if getattr(namespace, "bitrate", None) is not None:
        config["bitrate"] = namespace.bitrate
    extra = dict(getattr(namespace, "bus_kwargs", None) or {})
    if interface == "udp_multicast":
        config.update(port=MULTICAST_PORT, hop_limit=1)
        config[MULTICAST_INTERFACE] = str(extra.pop("interface", None)
                                          or os.environ.get(multicast_scope.ENVIRONMENT)
                                          or multicast_scope.LOOPBACK)
    config.update(extra)
    return config


def can_kwargs(config: dict[str, Any]) -> dict[str, Any]:
    """The resolved configuration without hevhil's own keys: what `can.Bus` takes."""
    return {k: v for k, v in config.items() if k != MULTICAST_INTERFACE}


def describe(config: dict[str, Any]) -> str:
    """One line naming the resolved bus, e.g. 'udp_multicast 239.74.163.2 port=43113 ...'."""
    extras = " ".join(f"{k}={v}" for k, v in sorted(config.items())
                      if k not in {"interface", "channel", "can_filters", MULTICAST_INTERFACE})
    scope = (multicast_scope.describe(config[MULTICAST_INTERFACE])
             if MULTICAST_INTERFACE in config else "")
    parts = (config["interface"], str(config["channel"]), extras, scope)
    return " ".join(part for part in parts if part)


def receive_filters(receive_ids: Iterable[int]) -> list[dict[str, Any]]:
    """Exact-match standard-ID filters (python-can applies them in software where needed)."""
    return [{"can_id": can_id, "can_mask": STANDARD_MASK, "extended": False}
            for can_id in sorted(set(receive_ids))]


# The interfaces hevhil documents: python-can passes unknown keywords on silently, so a typo in
# --bus-kwargs (prot=43113) would run on another bus than the one asked for.
CHECKED_INTERFACES = ("socketcan", "udp_multicast")
_FACTORY_KEYWORDS = {"interface", "channel", "bitrate", "data_bitrate", "can_filters"}


def check_keywords(config: dict[str, Any]) -> None:
    """BusError naming any keyword a documented interface does not take."""
    interface = config["interface"]
    if interface not in CHECKED_INTERFACES:
        return
    module, name = can.interfaces.BACKENDS[interface]
    try:
        bus_class = getattr(importlib.import_module(module), name)
    except (ImportError, AttributeError):
        return  # python-can will say what is missing when the bus is opened
    known = (set(inspect.signature(bus_class.__init__).parameters) | _FACTORY_KEYWORDS) - {
        "self", "kwargs"}
    unknown = sorted(set(can_kwargs(config)) - known)
    if unknown:
        raise BusError(f"--bus-kwargs: {interface} takes no {', '.join(unknown)} "
                       f"(it takes {', '.join(sorted(known - _FACTORY_KEYWORDS))})")


def open_bus(namespace: argparse.Namespace,
             receive_ids: Iterable[int] | None = None) -> tuple[can.BusABC, str]:
    """Open the resolved bus filtered to `receive_ids` (None: everything)."""
    config = resolve(namespace)
    check_keywords(config)
    description = describe(config)
    ids = None if receive_ids is None else sorted(set(receive_ids))
    if ids is not None:
        config["can_filters"] = receive_filters(ids)
    try:
        bus = can.Bus(**can_kwargs(config))
    except Exception as exc:  # python-can raises OSError, CanError, ValueError, ImportError...
        reason = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        if getattr(exc, "errno", None) == errno.EAFNOSUPPORT and config["interface"] == "socketcan":
            reason += " (this kernel has no SocketCAN; the udp_multicast bus needs none)"
        raise _cannot_open(config, reason) from exc
    if MULTICAST_INTERFACE in config:
        try:
            multicast_scope.confine_bus(bus, str(config["channel"]), config[MULTICAST_INTERFACE])
        except OSError as exc:
            bus.shutdown()
            raise _cannot_open(config, str(exc)) from exc
    if ids is not None and config["interface"] == "udp_multicast":
        description += f" ({udp_filter.attach(bus, ids)})"
    deepen_receive_buffer(bus)
    return bus, description


def deepen_receive_buffer(bus: can.BusABC, size: int = RECEIVE_BUFFER) -> int:
    """Ask for a `size`-byte socket receive buffer; the size the kernel granted (0: none).

    A reader that is not scheduled for a while must not lose frames: a lockstep run plays
    several times faster than real time (~10 k frames/s), and a real-time plant that was
    stalled runs its late steps back to back (a second's worth of frames in a few hundred ms).
    The default buffer of ~200 kB holds a few hundred datagrams; a node whose socket
    overflowed loses steps by the hundred, more than its 8-bit Step can tell. SO_RCVBUFFORCE
    passes net.core.rmem_max as root; otherwise the kernel caps SO_RCVBUF there.
    """
    try:
        fileno = bus.fileno()
    except (AttributeError, NotImplementedError, OSError):
        return 0
    if fileno is None or fileno < 0:
        return 0
    with socket.socket(fileno=os.dup(fileno)) as sock:  # a second handle, same socket
        for option in (SO_RCVBUFFORCE, socket.SO_RCVBUF):
            try:
                sock.setsockopt(socket.SOL_SOCKET, option, size)
                break
            except OSError:
                continue
        return int(sock.getsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF))


def _cannot_open(config: dict[str, Any], reason: str) -> BusError:
    return BusError(f"cannot open CAN bus interface={config['interface']} "
                    f"channel={config['channel']}: {reason}")


def free_udp_port() -> int:
    """A UDP port no socket on this host uses now: isolates one run's multicast bus."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.bind(("", 0))
        return int(probe.getsockname()[1])
