import pytest
from dbw_can_bridge.transport import (
    UDP_MULTICAST_IPV4_GROUP,
    CanTransport,
    TransportError,
    open_bus,
    resolve_transport,
    socketcan_available,
)


def test_explicit_parameters_win_over_environment():
    env = {'ECO_CAN_INTERFACE': 'socketcan', 'ECO_CAN_CHANNEL': 'can1'}
    assert resolve_transport('udp_multicast', '239.0.0.9', env) == CanTransport(
        'udp_multicast', '239.0.0.9')


def test_environment_is_used_when_parameters_are_empty():
    env = {'ECO_CAN_INTERFACE': 'socketcan', 'ECO_CAN_CHANNEL': 'can1'}
    assert resolve_transport('', '', env) == CanTransport('socketcan', 'can1')


def test_default_follows_vcan0_presence():
    chosen = resolve_transport('', '', {})
    if socketcan_available('vcan0'):
        assert chosen == CanTransport('socketcan', 'vcan0')
    else:
        assert chosen == CanTransport('udp_multicast', UDP_MULTICAST_IPV4_GROUP)


def test_udp_multicast_defaults_to_the_ipv4_group_not_python_cans_ipv6_default():
    assert resolve_transport('udp_multicast', '', {}).channel == '239.74.163.2'


def test_unknown_interface_is_rejected_with_the_supported_list():
    with pytest.raises(TransportError, match='socketcan, udp_multicast'):
        resolve_transport('pcan', '', {})


def test_missing_socketcan_interface_names_the_cure():
    with pytest.raises(TransportError, match='ip link add dev nocan7 type vcan'):
        open_bus(CanTransport('socketcan', 'nocan7'))


def test_virtual_bus_round_trip():
    import can
    a = open_bus(CanTransport('virtual', 'eco_transport_test'))
    b = open_bus(CanTransport('virtual', 'eco_transport_test'))
    try:
        a.send(can.Message(arbitration_id=0x1B2, data=b'\x01' * 8, is_extended_id=False))
        got = b.recv(1.0)
        assert got is not None and got.arbitration_id == 0x1B2
    finally:
        a.shutdown()
        b.shutdown()
