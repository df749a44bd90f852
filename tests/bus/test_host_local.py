"""The default udp_multicast bus stays on this host; a LAN is used only when asked for.

The unit tests read the socket's options. The stand-in LAN test builds two network namespaces
joined by a veth pair (each with its end as default route, as a host's LAN interface is) and
puts a stock python-can listener in the second: a default `hevhil run` in the first is not
heard there, the same run with `interface=` the first end's address is.
"""

from __future__ import annotations

import argparse
import functools
import json
import os
import shutil
import socket
import subprocess
import sys
import uuid
from collections.abc import Iterator
from pathlib import Path

import can
import pytest

from hevhil.canio import bus as hbus
from hevhil.canio import multicast_scope
from hevhil.errors import BusError

LISTENER = Path(__file__).with_name("lan_listener.py")
WAIT_S = 2.0
RUN_TIMEOUT_S = 120.0
LAN_A, LAN_B = "198.18.0.1", "198.18.0.2"  # the benchmarking range: no real network's


def parse(*argv: str) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    hbus.add_bus_arguments(parser)
    return parser.parse_args(["-i", "udp_multicast", *argv])


def sending_interface(bus: can.BusABC) -> str:
    with socket.socket(fileno=os.dup(bus.fileno())) as sock:
        return socket.inet_ntoa(sock.getsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_IF, 4))


@pytest.fixture(autouse=True)
def no_interface_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv(multicast_scope.ENVIRONMENT, raising=False)


def test_default_bus_sends_on_loopback_and_says_so() -> None:
    bus, description = hbus.open_bus(parse("--bus-kwargs", f"port={hbus.free_udp_port()}"))
    try:
        assert sending_interface(bus) == "127.0.0.1"
        assert "interface=127.0.0.1: this host only" in description
    finally:
        bus.shutdown()


def test_frames_cross_between_two_buses_on_loopback() -> None:
    args = parse("--bus-kwargs", f"port={hbus.free_udp_port()}", "interface=lo")
    sender, _ = hbus.open_bus(args)
    receiver, description = hbus.open_bus(args, [0x42])
    try:
        assert "interface=lo: this host only" in description
        sender.send(can.Message(arbitration_id=0x42, data=b"lo", is_extended_id=False))
        frame = receiver.recv(WAIT_S)
        assert frame is not None and bytes(frame.data) == b"lo"
    finally:
        sender.shutdown()
        receiver.shutdown()


def test_interface_keyword_beats_the_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(multicast_scope.ENVIRONMENT, "eth7")
    assert hbus.resolve(parse())[hbus.MULTICAST_INTERFACE] == "eth7"
    config = hbus.resolve(parse("--bus-kwargs", "interface=127.0.0.2"))
    assert config[hbus.MULTICAST_INTERFACE] == "127.0.0.2" and "interface" in config
    assert config["interface"] == "udp_multicast"  # python-can's own key is untouched


def test_an_interface_that_does_not_exist_is_one_line_naming_it() -> None:
    with pytest.raises(BusError, match="no network interface 'nosuch0'") as caught:
        hbus.open_bus(parse("--bus-kwargs", f"port={hbus.free_udp_port()}", "interface=nosuch0"))
    assert "\n" not in str(caught.value)


def test_an_address_this_host_does_not_have_is_one_line_naming_it() -> None:
    with pytest.raises(BusError, match="cannot send on interface '192.0.2.77'"):
        hbus.open_bus(parse("--bus-kwargs", f"port={hbus.free_udp_port()}",
                            "interface=192.0.2.77"))


def test_junk_sender_sends_on_the_interface_it_is_given() -> None:
    with multicast_scope.sender("127.0.0.1") as sock:
        raw = sock.getsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_IF, 4)
        assert socket.inet_ntoa(raw) == "127.0.0.1"
        assert sock.getsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_TTL) == 1


# -- the stand-in LAN -----------------------------------------------------------------------

@functools.cache
def _lan_unavailable() -> str | None:
    if os.geteuid() != 0:
        return "the stand-in LAN needs root (network namespaces and a veth pair)"
    if shutil.which("ip") is None:
        return "the stand-in LAN needs iproute2's `ip` (network namespaces and veth)"
    probe = f"hevhil-lan-probe-{os.getpid()}"
    try:
        _ip("netns", "add", probe)
    except subprocess.CalledProcessError as exc:
        return f"cannot make network namespaces here: {exc.stderr.decode().strip()}"
    _ip("netns", "delete", probe)
    return None


def _ip(*argv: str) -> None:
    subprocess.run(["ip", *argv], check=True, capture_output=True, timeout=30)


@pytest.fixture()
def lan() -> Iterator[tuple[str, str]]:
    """Two namespaces on a veth pair, 198.18.0.1 and .2, each end their default route."""
    tag = uuid.uuid4().hex[:6]
    a, b = f"hevhil-lan-a-{tag}", f"hevhil-lan-b-{tag}"
    end_a, end_b = f"hla{tag}", f"hlb{tag}"
    _ip("netns", "add", a)  # the skip condition made one already: a failure here is real
    _ip("netns", "add", b)
    try:
        _ip("link", "add", end_a, "netns", a, "type", "veth", "peer", "name", end_b, "netns", b)
        for ns, end, address in ((a, end_a, LAN_A), (b, end_b, LAN_B)):
            _ip("-n", ns, "addr", "add", f"{address}/24", "dev", end)
            _ip("-n", ns, "link", "set", end, "up")
            _ip("-n", ns, "link", "set", "lo", "up")
            _ip("-n", ns, "route", "add", "default", "dev", end)
        yield a, b
    finally:
        for ns in (a, b):
            subprocess.run(["ip", "netns", "del", ns], capture_output=True, timeout=30)


def _transmitted(ns: str) -> int:
    """Packets the first host's LAN end has sent so far."""
    done = subprocess.run(["ip", "-n", ns, "-s", "-j", "link", "show"], capture_output=True,
                          text=True, check=True, timeout=30)
    return sum(link["stats64"]["tx"]["packets"] for link in json.loads(done.stdout)
               if link["ifname"] != "lo")


def _run_and_listen(lan: tuple[str, str], *bus_kwargs: str) -> tuple[int, int]:
    """(frames the neighbour heard, packets the first host's LAN end sent) during a short
    lockstep `hevhil run` in the first host."""
    a, b = lan
    port = str(hbus.free_udp_port())
    listener = subprocess.Popen(["ip", "netns", "exec", b, sys.executable, str(LISTENER), port],
                                stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        assert listener.stdout is not None and listener.stdin is not None
        assert listener.stdout.readline().strip() == "ready"
        before = _transmitted(a)
        env = {k: v for k, v in os.environ.items() if k != multicast_scope.ENVIRONMENT}
        run = subprocess.run(
            ["ip", "netns", "exec", a, sys.executable, "-m", "hevhil.cli", "run", "--clock",
             "lockstep", "--duration", "1", "-i", "udp_multicast", "--bus-kwargs",
             f"port={port}", *bus_kwargs], capture_output=True, text=True, env=env,
            timeout=RUN_TIMEOUT_S)
        assert run.returncode == 0, run.stderr
        sent = _transmitted(a) - before
        listener.stdin.close()
        return int(listener.stdout.read()), sent
    finally:
        listener.kill()
        listener.wait()
        for stream in (listener.stdin, listener.stdout):
            if stream is not None:
                stream.close()


@pytest.mark.skipif(_lan_unavailable() is not None, reason=str(_lan_unavailable()))
def test_a_neighbour_on_the_lan_hears_nothing_by_default_and_everything_when_asked(
        lan: tuple[str, str]) -> None:
    heard, sent = _run_and_listen(lan)
    # Not one frame; the few packets are python-can's IGMP joins on the default interface
    # (before hevhil moves the membership to lo) and the link's own IPv6 chatter: 4-7 seen.
    assert heard == 0 and sent < 20
    # 1 s of lockstep at 2 ms: 500 ECU_Command, 500 PLANT_Speeds, 500 PLANT_Torques and more
    # go out on the link. Lockstep sends them as fast as the nodes can, faster than a Python
    # listener reads on a busy host, so the neighbour hears some of them, not a set count.
    heard, sent = _run_and_listen(lan, f"interface={LAN_A}")
    assert sent >= 1500 and heard > 0
