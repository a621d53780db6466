"""DDS endpoints for the G1's two topics, on Cyclone DDS (the middleware of Unitree's SDK), bound to one
network interface and one domain.

Topics are created with the G1's types as the robot's side declares them (`idl`: the vendor's type names
and members, one-byte members as XTypes' TK_BYTE), so that Cyclone DDS 0.10 peers, the robot's own, match
them and never see a type object they cannot read; samples travel as CDR bytes made by `wire` (written
and taken raw through cyclonedds' C calls: no Python serializer on the hot path). QoS: Cyclone's
defaults, as the vendor's ChannelFactory uses (it passes none). The reader keeps the latest sample only
(KEEP_LAST 1); the log has its own reader (every sample).

Discovery: on a network interface, the vendor's configuration (SPDP by multicast). On `lo`, which has
no multicast flag, Cyclone DDS 0.10 turns multicast off and looks for peers by unicast on 127.0.0.1's
participant-index ports, while Cyclone 11 keeps multicast on lo: the two never discover each other there
with the vendor's configuration. So on lo both: the vendor's multicast, and a participant index with
127.0.0.1 as a peer.
"""

from __future__ import annotations

import time

import numpy as np

from cmr_deploy.core.errors import CmrError, one_line
from cmr_deploy.real.dds import wire

# one interface, no tracing: the vendor's ChannelConfigHasInterface without its log file
CONFIG = (
    '<CycloneDDS><Domain Id="any"><General><Interfaces>'
    '<NetworkInterface name="{iface}" priority="default" multicast="default"/>'
    "</Interfaces></General></Domain></CycloneDDS>"
)
# loopback: the vendor's, plus unicast discovery to 127.0.0.1 on the participant indices' ports (Cyclone
# 0.10's way on lo) beside multicast (Cyclone 11's way on lo)
LOOPBACK_CONFIG = (
    '<CycloneDDS><Domain Id="any"><General><Interfaces>'
    '<NetworkInterface name="lo" priority="default" multicast="default"/></Interfaces></General>'
    '<Discovery><ParticipantIndex>auto</ParticipantIndex><Peers><Peer address="127.0.0.1"/></Peers></Discovery>'
    "</Domain></CycloneDDS>"
)
ROBOT_DDS = "Cyclone DDS 0.10"  # the G1's (unitree_sdk2 bundles 0.10.x; unitree_sdk2_python pins 0.10.2)


def config(interface: str) -> str:
    """The Cyclone DDS configuration for one interface (module docstring: why lo differs)."""
    return LOOPBACK_CONFIG if interface == "lo" else CONFIG.format(iface=interface)


def _installed() -> str | None:
    """The version of the cyclonedds package this process runs (None: not installed as a package)."""
    from importlib import metadata

    try:
        return metadata.version("cyclonedds")
    except metadata.PackageNotFoundError:
        return None


def dds_version() -> str:
    """'Cyclone DDS <version>' of the cyclonedds package this process runs."""
    return f"Cyclone DDS {_installed() or '(version unknown)'}"


def _types():
    try:
        from cmr_deploy.real.dds.idl import LowCmd_, LowState_
    except ImportError as e:
        raise CmrError(
            f"the robot's wire needs cyclonedds ({e.name} is missing): pip install 'cmr-deploy[robot]'"
        ) from None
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
            self._domain = Domain(domain, config(interface))
            self.participant = DomainParticipant(domain)
        except Exception as e:
            raise CmrError(f"DDS on interface {interface}, domain {domain}: {one_line(e, 160)}") from None
        self.LowState, self.LowCmd = _types()

    def writer(self, topic: str) -> Writer:
        return Writer(self, topic)

    def reader(self, topic: str, depth: int = 1) -> Reader:
        return Reader(self, topic, depth)


def _kind(bus: Bus, topic: str):
    if topic == wire.STATE_TOPIC:
        return bus.LowState, wire.STATE_LAYOUT
    if topic == wire.CMD_TOPIC:
        return bus.LowCmd, wire.CMD_LAYOUT
    if topic == wire.HEIGHT_MAP_TOPIC:
        from cmr_deploy.real.dds.idl import HeightMap_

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
        """Readers of this topic matched on the bus."""
        return matched_count(self._w, "get_matched_subscriptions")


class Reader:
    """Takes the newest record of a topic (KEEP_LAST 1: the control loop's), with the time it was taken;
    or, with `depth` > 1, every sample as its bytes (`take_all`: the log's)."""

    def __init__(self, bus: Bus, topic: str, depth: int = 1):
        from cyclonedds.qos import Policy, Qos
        from cyclonedds.sub import DataReader
        from cyclonedds.topic import Topic

        idl_type, self.layout = _kind(bus, topic)
        self.topic, self._participant = topic, bus.participant
        self._r = DataReader(bus.participant, Topic(bus.participant, topic, idl_type),
                             qos=Qos(Policy.History.KeepLast(depth)))
        self.depth = depth
        self._take, self._ref = _take_call(), self._r._ref
        self.data = b""
        self.malformed = 0

    def take(self) -> tuple[np.ndarray, float] | None:
        """(record, monotonic receipt time s) of the newest sample not yet taken, or None; its CDR bytes
        as received stay in `data` (for the log: no second serialization)."""
        ret = self._take(self._ref, 1)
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

    def take_all(self) -> list[bytes]:
        """The CDR bytes of every sample received since the last call, oldest first (at most `depth`)."""
        ret = self._take(self._ref, self.depth)
        if isinstance(ret, int) or not ret:
            return []
        return [data for data, info in ret if info.valid_data]

    def writers(self) -> int:
        """Writers of this topic matched on the bus (another controller on rt/lowcmd, for instance)."""
        return matched_count(self._r, "get_matched_publications")

    def unmatched(self) -> list[str]:
        """Type names of the writers of this topic on the domain that did not match this reader (another
        type, or type information this process cannot read): discovery's record, read once (on cyclonedds
        0.10, which names no matched writer, all of them when fewer matched than were seen)."""
        from cyclonedds.builtin import BuiltinDataReader, BuiltinTopicDcpsPublication

        r = BuiltinDataReader(self._participant, BuiltinTopicDcpsPublication)
        seen = [p for p in r.take(N=256) if p.topic_name == self.topic]
        if not hasattr(self._r, "get_matched_publications"):
            return [p.type_name for p in seen] if len(seen) > self.writers() else []
        ours = {str(self._r.get_matched_publication_data(h).key) for h in self._r.get_matched_publications()}
        return [p.type_name for p in seen if str(p.key) not in ours]


def matched_count(entity, method: str) -> int:
    """Matched endpoints of a reader or writer (cyclonedds 0.10's Python has no call for it: the C library's
    matched status, its current count)."""
    if hasattr(entity, method):
        return len(getattr(entity, method)())
    import ctypes

    from cyclonedds.internal import dds_c_t, load_cyclonedds

    pub = method == "get_matched_subscriptions"
    st = dds_c_t.publication_matched_status() if pub else dds_c_t.subscription_matched_status()
    name = "dds_get_publication_matched_status" if pub else "dds_get_subscription_matched_status"
    getattr(load_cyclonedds(), name)(ctypes.c_int32(entity._ref), ctypes.byref(st))
    return int(st.current_count)


def _take_call():
    """cyclonedds' raw take: (reader, N) -> samples, as (reader, mask, N) on 0.11 and later, (reader, N) on 0.10."""
    from cyclonedds._clayer import ddspy_take

    if _version() >= (0, 11):
        return lambda ref, n: ddspy_take(ref, 0, n)
    return ddspy_take


def _version() -> tuple[int, int]:
    """(major, minor) of the installed cyclonedds; (11, 0), this package's pin, when it cannot be read."""
    try:
        major, minor = (_installed() or "").split(".")[:2]
        return int(major), int(minor)
    except ValueError:
        return (11, 0)
