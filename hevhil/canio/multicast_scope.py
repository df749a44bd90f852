"""Which network interface a udp_multicast bus sends and listens on: loopback unless asked.

python-can's udp_multicast bus joins its group on INADDR_ANY and sends with the kernel's
default multicast interface, which is the host's LAN interface: TTL 1 keeps the frames from
being routed, not from going out on the link, where every host on the segment hears them and
can send into the bench. hevhil's default is the loopback interface: the socket sends with
``IP_MULTICAST_IF`` 127.0.0.1 and its membership moves from the default interface to ``lo``,
so only processes on this host take part (Linux needs no MULTICAST flag on ``lo`` for this).
A LAN or a container bridge is chosen explicitly, by address or interface name, with
``--bus-kwargs interface=ADDRESS|NAME`` or the ``HEVHIL_MULTICAST_INTERFACE`` environment.

Other processes on the host that open a stock python-can udp_multicast bus on the same port
still receive the frames: Linux delivers a multicast datagram that an interface accepted to
every socket bound to its port (``IP_MULTICAST_ALL``, on by default).

python-can's own join happens before hevhil can move it, so opening a bus on a host whose
default route is a LAN sends that interface one IGMP membership report and one leave: no frame.
"""

from __future__ import annotations

import ipaddress
import os
import socket
import struct

import can

ENVIRONMENT = "HEVHIL_MULTICAST_INTERFACE"
LOOPBACK = "127.0.0.1"


def _mreqn(group: str, interface: str) -> bytes:
    """``struct ip_mreqn`` for a group and an interface given by IPv4 address or name."""
    try:
        address, index = socket.inet_aton(str(ipaddress.IPv4Address(interface))), 0
    except ValueError:
        address, index = socket.inet_aton("0.0.0.0"), socket.if_nametoindex(interface)
    return socket.inet_aton(group) + address + struct.pack("@i", index)


def is_host_local(interface: str) -> bool:
    """True for the loopback interface, by address (127.0.0.0/8) or by the name ``lo``."""
    try:
        return ipaddress.IPv4Address(interface).is_loopback
    except ValueError:
        return interface == "lo"


def describe(interface: str) -> str:
    """A few words for the bus line: where the frames go."""
    if is_host_local(interface):
        return f"interface={interface}: this host only"
    return f"interface={interface}: every host on that link can hear and send"


def confine(sock: socket.socket, group: str, interface: str) -> None:
    """Send on `interface` and listen on it alone (python-can joined on the default one).

    OSError saying what failed if the interface does not exist or has no IPv4 address: the
    caller names the bus it was opening."""
    try:
        request = _mreqn(group, interface)
    except OSError as exc:  # if_nametoindex: no such interface
        raise OSError(f"no network interface {interface!r}") from exc
    try:
        sock.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_IF, request)
    except OSError as exc:
        raise OSError(f"cannot send on interface {interface!r}: {exc.strerror}") from exc
    default_join = socket.inet_aton(group) + struct.pack("@I", socket.INADDR_ANY)
    try:
        sock.setsockopt(socket.IPPROTO_IP, socket.IP_DROP_MEMBERSHIP, default_join)
    except OSError:
        pass  # python-can's join found no default interface: nothing to leave
    try:
        sock.setsockopt(socket.IPPROTO_IP, socket.IP_ADD_MEMBERSHIP, request)
    except OSError as exc:
        raise OSError(f"cannot join {group} on interface {interface!r}: {exc.strerror}") from exc


def confine_bus(bus: can.BusABC, group: str, interface: str) -> None:
    """`confine` on a python-can udp_multicast bus's socket (a second handle, same socket)."""
    with socket.socket(fileno=os.dup(bus.fileno())) as sock:
        confine(sock, group, interface)


def sender(interface: str) -> socket.socket:
    """A plain UDP socket that sends multicast on `interface` with TTL 1 (junk datagrams)."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_TTL, 1)
    sock.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_IF, _mreqn("0.0.0.0", interface))
    return sock

