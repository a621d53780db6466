"""The bytes on the wire against the vendor's own: unitree_sdk2py's unitree_hg types (cyclonedds'
serializer) and its CRC, field for field, over random messages; the remote's byte layout."""

from __future__ import annotations

import struct

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cmr_deploy.real.dds import wire

hg = pytest.importorskip("unitree_sdk2py.idl.default")
from unitree_sdk2py.utils.crc import CRC  # noqa: E402

f32 = st.floats(-1e3, 1e3, width=32)
u8 = st.integers(0, 255)


@settings(max_examples=25, deadline=None)
@given(tick=st.integers(0, 2**32 - 1), mm=u8, quat=st.lists(f32, min_size=4, max_size=4),
       q=st.lists(f32, min_size=35, max_size=35), remote=st.lists(u8, min_size=40, max_size=40),
       temp=st.integers(-32768, 32767))
def test_lowstate_bytes_and_crc_are_the_vendors(tick, mm, quat, q, remote, temp):
    m = hg.unitree_hg_msg_dds__LowState_()
    m.tick, m.mode_machine, m.imu_state.quaternion, m.imu_state.temperature = tick, mm, quat, temp
    m.wireless_remote = remote
    rec = wire.new_state()
    rec["tick"], rec["mode_machine"], rec["imu_state"]["quaternion"], rec["imu_state"]["temperature"] = (
        tick, mm, quat, temp)
    rec["wireless_remote"] = remote
    for i, v in enumerate(q):
        m.motor_state[i].q, m.motor_state[i].mode = v, i
        rec["motor_state"]["q"][i], rec["motor_state"]["mode"][i] = v, i
    m.crc = CRC().Crc(m)
    wire.sign(rec)
    assert int(rec["crc"]) == m.crc
    assert wire.STATE_LAYOUT.to_cdr(rec) == m.serialize()
    back = wire.STATE_LAYOUT.from_cdr(m.serialize())
    assert wire.crc_ok(back) and int(back["tick"]) == tick and back["motor_state"]["q"][7] == rec["motor_state"]["q"][7]


@settings(max_examples=25, deadline=None)
@given(mm=u8, q=st.lists(f32, min_size=35, max_size=35), kp=st.lists(f32, min_size=35, max_size=35),
       mode=st.lists(st.integers(0, 1), min_size=35, max_size=35))
def test_lowcmd_bytes_and_crc_are_the_vendors(mm, q, kp, mode):
    m = hg.unitree_hg_msg_dds__LowCmd_()
    m.mode_machine = mm
    rec = wire.new_cmd()
    rec["mode_machine"] = mm
    for i in range(35):
        m.motor_cmd[i].q, m.motor_cmd[i].kp, m.motor_cmd[i].mode = q[i], kp[i], mode[i]
    rec["motor_cmd"]["q"], rec["motor_cmd"]["kp"], rec["motor_cmd"]["mode"] = q, kp, mode
    m.crc = CRC().Crc(m)
    wire.sign(rec)
    assert int(rec["crc"]) == m.crc
    assert wire.CMD_LAYOUT.to_cdr(rec) == m.serialize()
    rec["motor_cmd"]["kp"][3] += 1.0  # a changed field: the CRC no longer holds
    assert not wire.crc_ok(rec)


def test_remote_layout():
    raw = wire.remote_bytes(buttons=(1 << wire.BUTTONS["A"]) | (1 << wire.BUTTONS["start"]), lx=0.25, rx=-0.5,
                            ry=0.125, l2=1.0, ly=-0.75)
    b = bytes(raw)
    assert struct.unpack_from("<H", b, 2)[0] == (1 << 8) | (1 << 2)
    assert struct.unpack_from("<5f", b, 4) == (0.25, -0.5, 0.125, 1.0, -0.75)  # lx, rx, ry, L2, ly at 4..20
    r = wire.read_remote(raw)
    assert r["ly"] == -0.75 and r["lx"] == 0.25 and r["buttons"] == (1 << 8) | (1 << 2)


def test_short_or_foreign_frames_are_refused():
    from cmr_deploy.core.errors import CmrError

    with pytest.raises(CmrError, match="LowState_: 10 bytes"):
        wire.STATE_LAYOUT.from_cdr(b"\0\1\0\0" + bytes(6))
    with pytest.raises(CmrError, match="little-endian"):
        wire.CMD_LAYOUT.from_cdr(b"\0\0\0\0" + bytes(2000))
    assert np.all(wire.new_cmd()["motor_cmd"]["mode"] == 0)


@settings(max_examples=25, deadline=None)
@given(mm=u8, q=st.lists(f32, min_size=35, max_size=35), tau=st.lists(f32, min_size=35, max_size=35))
def test_the_crc_without_the_vendors_library_is_the_vendors(mm, q, tau):
    """Where the vendor's CRC library is missing (Python 3.10 installs: no unitree_sdk2py), the CRC through
    zlib gives the vendor's CRC class's value, word for word."""
    m = hg.unitree_hg_msg_dds__LowCmd_()
    m.mode_machine = mm
    rec = wire.new_cmd()
    rec["mode_machine"] = mm
    for i in range(35):
        m.motor_cmd[i].q, m.motor_cmd[i].tau = q[i], tau[i]
    rec["motor_cmd"]["q"], rec["motor_cmd"]["tau"] = q, tau
    words = np.frombuffer(rec.tobytes(), "<u4")[:-1]
    assert wire._crc_zlib(words) == CRC().Crc(m)
