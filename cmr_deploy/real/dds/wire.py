"""The G1's wire: unitree_hg LowState_ (rt/lowstate) and LowCmd_ (rt/lowcmd), as numpy records, their
CDR bytes and their CRC.

Why not the vendor's Python objects on the hot path: cyclonedds-python serializes a LowState_ (35
nested motor structs) in about 0.7-1.5 ms here, and the vendor's CRC packs it field by field in
Python (0.4 ms); at 500 Hz that is most of a core. So a message is a numpy record in the C struct's
layout (what the vendor's CRC covers), its CDR body the same bytes without the C padding that CDR
does not have (CDR aligns primitives, not structs: the first motor struct follows the previous field
directly), and the CRC the vendor's own `crc32_core` (unitree_sdk2py's shipped library, called on the
record's words). The topics are still registered with the vendor's IDL types, so DDS matches the
robot's; tests check these bytes and CRCs against the vendor's serializer and CRC field for field.

Units and frames: q rad, dq rad/s, tau N m, kp N m/rad, kd N m s/rad; imu quaternion (w, x, y, z),
body-to-world; gyroscope rad/s in the IMU (pelvis) frame; accelerometer m/s^2 (specific force, body).
"""

from __future__ import annotations

import ctypes
import zlib
from pathlib import Path
from typing import NamedTuple

import numpy as np

from cmr_deploy.core.errors import CmrError

NUM_MOTORS = 35  # the message's slots; the G1 uses 29 (core.g1)
CDR_HEADER = b"\x00\x01\x00\x00"  # CDR, little endian (what the vendor's serializer writes)
STATE_TOPIC, CMD_TOPIC = "rt/lowstate", "rt/lowcmd"
HEIGHT_MAP_TOPIC = "rt/heightmap"  # cmr-deploy's own topic (no Unitree topic carries a height map)

# the C structs' layouts (the vendor's CRC packs '<2I2B2xI' + '13fh2x' + 'B3x4f2hf7I' x 35 + '40B5I')
IMU = np.dtype([("quaternion", "<f4", 4), ("gyroscope", "<f4", 3), ("accelerometer", "<f4", 3), ("rpy", "<f4", 3),
                ("temperature", "<i2")], align=True)
MOTOR_STATE = np.dtype([("mode", "u1"), ("q", "<f4"), ("dq", "<f4"), ("ddq", "<f4"), ("tau_est", "<f4"),
                        ("temperature", "<i2", 2), ("vol", "<f4"), ("sensor", "<u4", 2), ("motorstate", "<u4"),
                        ("reserve", "<u4", 4)], align=True)
LOW_STATE = np.dtype([("version", "<u4", 2), ("mode_pr", "u1"), ("mode_machine", "u1"), ("tick", "<u4"),
                      ("imu_state", IMU), ("motor_state", MOTOR_STATE, NUM_MOTORS), ("wireless_remote", "u1", 40),
                      ("reserve", "<u4", 4), ("crc", "<u4")], align=True)
MOTOR_CMD = np.dtype([("mode", "u1"), ("q", "<f4"), ("dq", "<f4"), ("tau", "<f4"), ("kp", "<f4"), ("kd", "<f4"),
                      ("reserve", "<u4")], align=True)
LOW_CMD = np.dtype([("mode_pr", "u1"), ("mode_machine", "u1"), ("motor_cmd", MOTOR_CMD, NUM_MOTORS),
                    ("reserve", "<u4", 4), ("crc", "<u4")], align=True)
assert LOW_STATE.itemsize == 2092 and LOW_CMD.itemsize == 1004  # the vendor's CRC layouts

# where CDR's bytes differ from the C struct's: (start, stop) of C padding CDR does not carry
_STATE_GAP = (LOW_STATE.fields["imu_state"][1] + IMU.fields["temperature"][1] + 2, LOW_STATE.fields["motor_state"][1])
_CMD_GAP = (2, LOW_CMD.fields["motor_cmd"][1])


class _Layout:
    """C record <-> CDR body: the bytes before the motors, then the motors onward, with CDR's padding."""

    def __init__(self, name: str, dtype: np.dtype, gap: tuple[int, int]):
        self.name, self.dtype = name, dtype
        self.start, self.motors = gap  # C: [0, start) fields, [start, motors) padding, motors at `motors`
        mode_to_q = 4  # inside a motor struct: mode (u1) at 0, its first float at 4
        # CDR: after the fields, the motor's mode at `start`; its float at the next multiple of 4
        self.q_at = -(-(self.start + 1) // 4) * 4
        self.cdr_len = self.q_at + (dtype.itemsize - self.motors - mode_to_q)

    def to_cdr(self, rec: np.ndarray) -> bytes:
        raw = rec.tobytes()
        s, m, q_at = self.start, self.motors, self.q_at
        body = raw[:s] + raw[m : m + 1] + b"\0" * (q_at - s - 1) + raw[m + 4 :]
        return CDR_HEADER + body

    def from_cdr(self, data: bytes) -> np.ndarray:
        if len(data) < 4 + self.cdr_len or data[:2] != CDR_HEADER[:2]:
            raise CmrError(f"{self.name}: {len(data)} bytes, expected {4 + self.cdr_len} in little-endian CDR")
        body = data[4 : 4 + self.cdr_len]
        s, m, q_at = self.start, self.motors, self.q_at
        raw = body[:s] + b"\0" * (m - s) + body[s : s + 1] + b"\0\0\0" + body[q_at:]
        return np.frombuffer(bytearray(raw), self.dtype).reshape(())  # a writable 0-d record, padding zero


STATE_LAYOUT = _Layout("LowState_", LOW_STATE, _STATE_GAP)
CMD_LAYOUT = _Layout("LowCmd_", LOW_CMD, _CMD_GAP)


def _crc_library():
    """The vendor's crc32_core (unitree_sdk2py/utils/lib), or None where it has none for this CPU."""
    import platform

    try:
        import unitree_sdk2py.utils as u
    except ImportError:
        return None
    name = {"x86_64": "crc_amd64.so", "aarch64": "crc_aarch64.so"}.get(platform.machine())
    path = Path(u.__file__).parent / "lib" / (name or "")
    if not name or not path.is_file():
        return None
    lib = ctypes.CDLL(str(path))
    lib.crc32_core.argtypes = (ctypes.POINTER(ctypes.c_uint32), ctypes.c_uint32)
    lib.crc32_core.restype = ctypes.c_uint32
    return lib


_LIB = _crc_library()


_BIT_REVERSED = bytes(int(f"{b:08b}"[::-1], 2) for b in range(256))  # each byte's bits in reverse order


def _crc_words(words: np.ndarray) -> int:
    """Unitree's CRC32 (polynomial 0x04C11DB7, init 0xFFFFFFFF, 32-bit words MSB first, no final xor): the
    vendor's crc32_core where its library is, else through zlib's reflected CRC-32 (same polynomial): fed
    the words' big-endian bytes with each byte's bits reversed, from init 0xFFFFFFFF (zlib's value 0), its
    register (zlib's result inverted) holds the vendor's CRC bit-reversed (tests/real/test_wire.py checks
    both against the vendor's CRC class; microseconds, where the bit-by-bit loop took 3.7 ms)."""
    if _LIB is not None:
        w = np.ascontiguousarray(words, dtype="<u4")
        return int(_LIB.crc32_core(w.ctypes.data_as(ctypes.POINTER(ctypes.c_uint32)), len(w)))
    return _crc_zlib(words)


def _crc_zlib(words: np.ndarray) -> int:
    """`_crc_words` without the vendor's library (its docstring says how)."""
    reg = ~zlib.crc32(np.asarray(words, ">u4").tobytes().translate(_BIT_REVERSED), 0) & 0xFFFFFFFF
    return int(f"{reg:032b}"[::-1], 2)


def crc(rec: np.ndarray) -> int:
    """The CRC the vendor computes for a LowState_ or LowCmd_ record: over every word but the crc field."""
    words = np.frombuffer(rec.tobytes(), "<u4")
    return _crc_words(words[:-1])


def sign(rec: np.ndarray) -> np.ndarray:
    rec["crc"] = crc(rec)
    return rec


def crc_ok(rec: np.ndarray) -> bool:
    return int(rec["crc"]) == crc(rec)


def set_motors(cmd: np.ndarray, frame: dict[str, np.ndarray]) -> np.ndarray:
    """`cmd` with the frame's q, dq, kp, kd, tau on the first len(frame["q"]) motors, each enabled, signed."""
    mc, n = cmd["motor_cmd"], len(frame["q"])
    mc["mode"][:n] = 1
    for k in ("q", "dq", "kp", "kd", "tau"):
        mc[k][:n] = frame[k]
    return sign(cmd)


def new_state() -> np.ndarray:
    return np.zeros((), LOW_STATE)


def new_cmd() -> np.ndarray:
    return np.zeros((), LOW_CMD)


def remote_bytes(buttons: int = 0, lx: float = 0.0, rx: float = 0.0, ry: float = 0.0, l2: float = 0.0,
                 ly: float = 0.0) -> np.ndarray:
    """The 40-byte wireless_remote: bytes 2-3 a button bitfield, floats lx at 4, rx at 8, ry at 12, L2 at
    16, ly at 20 (the layout unitree_rl_gym's and unitree_rl_lab's deploys read)."""
    out = np.zeros(40, np.uint8)
    out[2:4] = np.frombuffer(np.uint16(buttons).tobytes(), np.uint8)
    out[4:24] = np.frombuffer(np.array([lx, rx, ry, l2, ly], "<f4").tobytes(), np.uint8)
    return out


def read_remote(raw: np.ndarray) -> dict[str, float | int]:
    """The sticks (-1..1) and the button bitfield of a wireless_remote."""
    f = np.frombuffer(np.asarray(raw, np.uint8)[4:24].tobytes(), "<f4")
    return {"buttons": int(np.frombuffer(np.asarray(raw, np.uint8)[2:4].tobytes(), "<u2")[0]),
            "lx": float(f[0]), "rx": float(f[1]), "ry": float(f[2]), "l2": float(f[3]), "ly": float(f[4])}


# unitree_rl_gym's KeyMap (deploy_real/common/remote_controller.py): bit index in the 16-bit field
BUTTONS = {"R1": 0, "L1": 1, "start": 2, "select": 3, "R2": 4, "L2": 5, "F1": 6, "F3": 7,
           "A": 8, "B": 9, "X": 10, "Y": 11, "up": 12, "right": 13, "down": 14, "left": 15}


class HeightMapMsg(NamedTuple):
    """cmr_deploy::msg::dds_::HeightMap_ on rt/heightmap: the ground around the pelvis, as the policy's
    height map samples it (`sim.sensors.HeightScanner`'s grid: rows along +x of the pelvis's heading
    frame, back to front; columns along +y, right to left; `spacing` m apart, centred on the pelvis).
    heights (rows, cols) = pelvis z - ground z (m, world vertical) at each grid point; `tick` the
    LowState tick (ms) of the pose it was sampled at."""

    tick: int
    spacing: float
    heights: np.ndarray


class _HeightMapLayout:
    """HeightMap_ {uint32 tick; float spacing; uint16 rows; uint16 cols; sequence<float> heights;} in
    little-endian CDR: tick at 0, spacing at 4, rows 8, cols 10, the sequence's length at 12, floats from 16."""

    name = "HeightMap_"
    head = np.dtype([("tick", "<u4"), ("spacing", "<f4"), ("rows", "<u2"), ("cols", "<u2"), ("n", "<u4")])

    def to_cdr(self, msg: HeightMapMsg) -> bytes:
        rows, cols = msg.heights.shape
        h = np.array((msg.tick, msg.spacing, rows, cols, rows * cols), self.head)
        return CDR_HEADER + h.tobytes() + np.ascontiguousarray(msg.heights, "<f4").tobytes()

    def from_cdr(self, data: bytes) -> HeightMapMsg:
        """One line for a malformed map: a wrong length, a grid whose size is not rows x cols, a value
        that is not finite (a mapping stack's unknown cell: the runtime refuses the map, never guesses)."""
        n0 = 4 + self.head.itemsize
        if len(data) < n0 or data[:2] != CDR_HEADER[:2]:
            raise CmrError(f"{self.name}: {len(data)} bytes, expected at least {n0} in little-endian CDR")
        h = np.frombuffer(data, self.head, 1, 4)[0]
        rows, cols, n = int(h["rows"]), int(h["cols"]), int(h["n"])
        if n != rows * cols or len(data) < n0 + 4 * n:
            raise CmrError(f"{self.name}: {n} heights in {len(data)} bytes for a {rows} x {cols} grid")
        heights = np.frombuffer(data, "<f4", n, n0).astype(float).reshape(rows, cols)
        if not np.isfinite(heights).all() or not np.isfinite(h["spacing"]):
            raise CmrError(f"{self.name}: a height or the spacing is not finite")
        return HeightMapMsg(int(h["tick"]), float(h["spacing"]), heights)


HEIGHT_MAP_LAYOUT = _HeightMapLayout()
