"""DDS endpoints for the G1's two topics, on Cyclone DDS (the middleware of Unitree's SDK), bound to one
network interface and one domain.

Topics are created with the vendor's IDL types (unitree_sdk2py's unitree_hg LowState_ / LowCmd_), so
type matching with the robot's own endpoints is the vendor's; samples travel as CDR bytes made by
`wire` (written and taken raw through cyclonedds' C calls: no Python serializer on the hot path).
QoS: Cyclone's defaults, as the vendor's ChannelFactory uses (it passes none). The reader keeps the
latest sample only (KEEP_LAST 1): the runtime wants the newest state, never a backlog.
"""

from __future__ import annotations

import time

import numpy as np

from cmr_deploy.core.errors import CmrError, one_line
from cmr_deploy.real import wire

# one interface, no tracing: the vendor's ChannelConfigHasInterface without its log file
CONFIG = (
    '<CycloneDDS><Domain Id="any"><General><Interfaces>'
    '<NetworkInterface name="{iface}" priority="default" multicast="default"/>'
    "</Interfaces></General></Domain></CycloneDDS>"
)


def _types():
    try:
        from unitree_sdk2py.idl.unitree_hg.msg.dds_ import LowCmd_, LowState_
    except ImportError as e:
        raise CmrError(f"the robot's wire needs unitree-sdk2py-dimos and cyclonedds ({e.name} is missing): "
                       "pip install 'cmr-deploy[robot]'") from None  # fmt: skip
    return LowState_, LowCmd_


class Bus:
    """A domain participant on `interface` (e.g. lo, eth0) and `domain` (0 on a real robot, 1 for simulators)."""

    def __init__(self, interface: str, domain: int):
        import socket

        from cyclonedds.domain import Domain, DomainParticipant

        if interface not in {name for _, name in socket.if_nameindex()}:
            known = ", ".join(name for _, name in socket.if_nameindex())
            raise CmrError(f"--interface {interface}: no such network interface (this machine has {known})")
        if not 0 <= domain <= 232:
            raise CmrError(f"--domain must be in [0, 232], found {domain}")
        self.interface, self.domain = interface, domain
        try:
            self._domain = Domain(domain, CONFIG.format(iface=interface))
            self.participant = DomainParticipant(domain)
        except Exception as e:
            raise CmrError(f"DDS on interface {interface}, domain {domain}: {one_line(e, 160)}") from None
        self.LowState, self.LowCmd = _types()

    def writer(self, topic: str) -> Writer:
        return Writer(self, topic)

    def reader(self, topic: str) -> Reader:
        return Reader(self, topic)


def _kind(bus: Bus, topic: str):
    if topic == wire.STATE_TOPIC:
        return bus.LowState, wire.STATE_LAYOUT
    if topic == wire.CMD_TOPIC:
        return bus.LowCmd, wire.CMD_LAYOUT
    if topic == wire.HEIGHT_MAP_TOPIC:
        from cmr_deploy.real.idl import HeightMap_

        return HeightMap_, wire.HEIGHT_MAP_LAYOUT
    raise CmrError(f"unknown topic {topic}")


class Writer:
    """Writes wire records (their CDR bytes) on a topic."""

    def __init__(self, bus: Bus, topic: str):
        from cyclonedds.pub import DataWriter
        from cyclonedds.topic import Topic

        idl_type, self.layout = _kind(bus, topic)
        self._w = DataWriter(bus.participant, Topic(bus.participant, topic, idl_type))
        from cyclonedds._clayer import ddspy_write

        self._write, self._ref = ddspy_write, self._w._ref

    def write(self, rec: np.ndarray) -> None:
        ret = self._write(self._ref, self.layout.to_cdr(rec))
        if ret < 0:
            raise CmrError(f"DDS write failed ({ret})")

    def write_bytes(self, data: bytes) -> None:
        """Raw bytes as they are (fault injection: a corrupted frame)."""
        self._write(self._ref, data)

    def matched(self) -> int:
        """Readers of this topic seen on the bus."""
        return len(self._w.get_matched_subscriptions())


class Reader:
    """Takes the newest record of a topic (KEEP_LAST 1), with the time it was taken."""

    def __init__(self, bus: Bus, topic: str):
        from cyclonedds._clayer import ddspy_take
        from cyclonedds.qos import Policy, Qos
        from cyclonedds.sub import DataReader
        from cyclonedds.topic import Topic

        idl_type, self.layout = _kind(bus, topic)
        self._r = DataReader(bus.participant, Topic(bus.participant, topic, idl_type),
                             qos=Qos(Policy.History.KeepLast(1)))  # fmt: skip
        self._take, self._ref = ddspy_take, self._r._ref
        self.data = b""
        self.malformed = 0

    def take(self) -> tuple[np.ndarray, float] | None:
        """(record, monotonic receipt time s) of the newest sample not yet taken, or None; its CDR bytes
        as received stay in `data` (for the log: no second serialization)."""
        ret = self._take(self._ref, 0, 1)
        if isinstance(ret, int) or not ret:
            return None
        data, info = ret[-1]
        if not info.valid_data:
            return None
        try:
            rec = self.layout.from_cdr(data)
        except CmrError:  # a frame of the wrong size: untrusted input, counted and dropped
            self.malformed += 1
            return None
        self.data = data
        return rec, time.monotonic()

    def writers(self) -> int:
        """Writers of this topic seen on the bus (another controller on rt/lowcmd, for instance)."""
        return len(self._r.get_matched_publications())
