"""The DDS types of cmr-deploy's topics, registered with Cyclone DDS so that peers match them.

The G1's own types (unitree_hg: LowCmd_, LowState_ and their members), with the vendor's type names and
members in the vendor's order, so a sample's CDR bytes are the vendor's. Their one-byte members are
`byte`, as the robot's side declares them (`octet` in unitree_sdk2's IDL; cyclonedds-python 0.10, which
unitree_sdk2_python pins, writes `uint8` as XTypes' TK_BYTE too). Cyclone DDS 0.11 and later write `uint8`
as XTypes 1.3's TK_UINT8, which Cyclone DDS 0.10 (the robot's) does not know: its discovery rejects the
type object ("ddsi_xt_type_init_impl with invalid type object") and the process then crashes; declared as
`byte`, the type information these classes give Cyclone 11 is byte for byte what 0.10 gives (tested:
tests/real/rehearsals/test_dds_versions.py). The bytes are written and read by `wire`'s layouts; these classes only
register the topics' types.

The vendor's RPC types (unitree_api: Request_, Response_ and their headers), which its services (the
motion_switcher among them) answer on rt/api/<service>/request and /response; the same rule for their
one-byte `binary` members.

And cmr-deploy's own: the height map a mapping stack (or the emulator) publishes on rt/heightmap, so that
other DDS programs (a ROS 2 bridge, `cyclonedds subscribe`) can match and decode it.
No `from __future__ import annotations` here: cyclonedds resolves the field types from the annotations."""

from dataclasses import dataclass

import cyclonedds.idl.annotations as annotate
from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import array, float32, int16, int32, int64, sequence, uint16, uint32

try:
    from cyclonedds.idl.types import byte
except ImportError:  # cyclonedds 0.10 has no `byte`: its `uint8` is TK_BYTE already
    from cyclonedds.idl.types import uint8 as byte


@dataclass
@annotate.final
@annotate.autoid("sequential")
class MotorCmd_(IdlStruct, typename="unitree_hg.msg.dds_.MotorCmd_"):
    mode: byte
    q: float32
    dq: float32
    tau: float32
    kp: float32
    kd: float32
    reserve: uint32


@dataclass
@annotate.final
@annotate.autoid("sequential")
class LowCmd_(IdlStruct, typename="unitree_hg.msg.dds_.LowCmd_"):
    mode_pr: byte
    mode_machine: byte
    motor_cmd: array[MotorCmd_, 35]
    reserve: array[uint32, 4]
    crc: uint32


@dataclass
@annotate.final
@annotate.autoid("sequential")
class MotorState_(IdlStruct, typename="unitree_hg.msg.dds_.MotorState_"):
    mode: byte
    q: float32
    dq: float32
    ddq: float32
    tau_est: float32
    temperature: array[int16, 2]
    vol: float32
    sensor: array[uint32, 2]
    motorstate: uint32
    reserve: array[uint32, 4]


@dataclass
@annotate.final
@annotate.autoid("sequential")
class IMUState_(IdlStruct, typename="unitree_hg.msg.dds_.IMUState_"):
    quaternion: array[float32, 4]
    gyroscope: array[float32, 3]
    accelerometer: array[float32, 3]
    rpy: array[float32, 3]
    temperature: int16


@dataclass
@annotate.final
@annotate.autoid("sequential")
class LowState_(IdlStruct, typename="unitree_hg.msg.dds_.LowState_"):
    version: array[uint32, 2]
    mode_pr: byte
    mode_machine: byte
    tick: uint32
    imu_state: IMUState_
    motor_state: array[MotorState_, 35]
    wireless_remote: array[byte, 40]
    reserve: array[uint32, 4]
    crc: uint32


@dataclass
@annotate.final
@annotate.autoid("sequential")
class RequestIdentity_(IdlStruct, typename="unitree_api.msg.dds_.RequestIdentity_"):
    id: int64  # the caller's request id (the vendor's: its monotonic clock in ns)
    api_id: int64


@dataclass
@annotate.final
@annotate.autoid("sequential")
class RequestLease_(IdlStruct, typename="unitree_api.msg.dds_.RequestLease_"):
    id: int64


@dataclass
@annotate.final
@annotate.autoid("sequential")
class RequestPolicy_(IdlStruct, typename="unitree_api.msg.dds_.RequestPolicy_"):
    priority: int32
    noreply: bool


@dataclass
@annotate.final
@annotate.autoid("sequential")
class RequestHeader_(IdlStruct, typename="unitree_api.msg.dds_.RequestHeader_"):
    identity: RequestIdentity_
    lease: RequestLease_
    policy: RequestPolicy_


@dataclass
@annotate.final
@annotate.autoid("sequential")
class Request_(IdlStruct, typename="unitree_api.msg.dds_.Request_"):
    header: RequestHeader_
    parameter: str  # JSON
    binary: sequence[byte]


@dataclass
@annotate.final
@annotate.autoid("sequential")
class ResponseStatus_(IdlStruct, typename="unitree_api.msg.dds_.ResponseStatus_"):
    code: int32  # 0: done; the vendor's error codes otherwise


@dataclass
@annotate.final
@annotate.autoid("sequential")
class ResponseHeader_(IdlStruct, typename="unitree_api.msg.dds_.ResponseHeader_"):
    identity: RequestIdentity_
    status: ResponseStatus_


@dataclass
@annotate.final
@annotate.autoid("sequential")
class Response_(IdlStruct, typename="unitree_api.msg.dds_.Response_"):
    header: ResponseHeader_
    data: str  # JSON
    binary: sequence[byte]


@dataclass
class HeightMap_(IdlStruct, typename="cmr_deploy::msg::dds_::HeightMap_"):
    tick: uint32  # the LowState tick (ms) of the pose the map was sampled at
    spacing: float32  # m between grid points
    rows: uint16  # along +x of the pelvis's heading frame, back to front
    cols: uint16  # along +y, right to left
    heights: sequence[float32]  # rows x cols, row-major: pelvis z - ground z (m)
