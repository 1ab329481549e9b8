"""CAN transport selection, shared by every CAN user (ECU sim, bridge, tracker, recorder).

Precedence: an explicit parameter, then ECO_CAN_INTERFACE / ECO_CAN_CHANNEL, then the
machine's default: SocketCAN on vcan0 where that interface exists, else python-can's
UDP multicast transport on its IPv4 group. python-can's own default channel for
udp_multicast is IPv6, which does not reach other processes on loopback, so the IPv4
group is always named explicitly.
"""
from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import can

UDP_MULTICAST_IPV4_GROUP = '239.74.163.2'  # can.interfaces.udp_multicast DEFAULT_GROUP_IPv4
SOCKETCAN_DEFAULT_CHANNEL = 'vcan0'
SUPPORTED_INTERFACES = ('socketcan', 'udp_multicast', 'virtual')


class TransportError(ValueError):
    """The configured CAN transport cannot be used; the message says why."""


@dataclass(frozen=True)
class CanTransport:
    interface: str
    channel: str

    def describe(self) -> str:
        return f'{self.interface}:{self.channel}'


def socketcan_available(channel: str = SOCKETCAN_DEFAULT_CHANNEL) -> bool:
    """True when a SocketCAN network interface of that name exists in this namespace."""
    return Path('/sys/class/net', channel).exists()


def default_transport() -> CanTransport:
    if socketcan_available(SOCKETCAN_DEFAULT_CHANNEL):
        return CanTransport('socketcan', SOCKETCAN_DEFAULT_CHANNEL)
    return CanTransport('udp_multicast', UDP_MULTICAST_IPV4_GROUP)


def resolve_transport(interface: str = '', channel: str = '',
                      env: Mapping[str, str] | None = None) -> CanTransport:
    """Resolve the transport from parameters, environment, then the machine default."""
    env = os.environ if env is None else env
    interface = interface or env.get('ECO_CAN_INTERFACE', '')
    channel = channel or env.get('ECO_CAN_CHANNEL', '')
    if not interface:
        fallback = default_transport()
        return CanTransport(fallback.interface, channel or fallback.channel)
    if interface not in SUPPORTED_INTERFACES:
        raise TransportError(f"CAN interface {interface!r} is not supported; "
                             f"use one of {', '.join(SUPPORTED_INTERFACES)}")
    if not channel:
        channel = {'socketcan': SOCKETCAN_DEFAULT_CHANNEL,
                   'udp_multicast': UDP_MULTICAST_IPV4_GROUP,
                   'virtual': 'eco_virtual'}[interface]
    return CanTransport(interface, channel)


def open_bus(transport: CanTransport, receive_own_messages: bool = False) -> can.BusABC:
    """Open a python-can bus on the transport, with an error that names the cure."""
    kwargs: dict = {'receive_own_messages': receive_own_messages}
    if transport.interface == 'udp_multicast':
        kwargs['hop_limit'] = 1  # never route CAN frames beyond this host
    elif transport.interface == 'socketcan':
        if not socketcan_available(transport.channel):
            raise TransportError(
                f'SocketCAN interface {transport.channel} does not exist here; create it '
                f'(modprobe vcan; ip link add dev {transport.channel} type vcan; '
                f'ip link set up {transport.channel}) or set ECO_CAN_INTERFACE=udp_multicast')
    try:
        return can.Bus(interface=transport.interface, channel=transport.channel, **kwargs)
    except (OSError, can.CanError) as err:
        raise TransportError(f'cannot open CAN bus {transport.describe()}: {err}') from err
