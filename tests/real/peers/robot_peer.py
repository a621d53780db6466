"""A G1 stand-in on the robot's own DDS: the vendor's Python SDK (unitree_sdk2py's channels, IDL types and
CRC) on cyclonedds 0.10.2, in a Python 3.10 process, as the robot's software runs it. Written against
the vendor's API only (nothing of cmr-deploy is imported), for tests/real/rehearsals/test_dds_versions.py.

    python robot_peer.py robot DOMAIN IFACE SECONDS   # LowState at 500 Hz (signed, ticking, upright,
                                                      # mode_machine 5); counts the LowCmd it receives;
                                                      # serves motion_switcher (the vendor's rpc Server),
                                                      # its motion control active ("ai") until released
    python robot_peer.py bare DOMAIN IFACE SECONDS    # the robot without the motion_switcher service
    python robot_peer.py switcher DOMAIN IFACE SECONDS  # the vendor's MotionSwitcherClient: CheckMode,
                                                      # ReleaseMode, CheckMode against a robot
    python robot_peer.py listen DOMAIN IFACE SECONDS  # counts the LowState it receives
    python robot_peer.py typeinfo                     # the vendor's types' XTypes information (sha1)

Prints one JSON line at the end: what arrived, how many with the vendor's CRC right, the cyclonedds
version."""

import hashlib
import json
import sys
import time
from importlib import metadata


def typeinfo() -> dict:
    from unitree_sdk2py.idl.unitree_api.msg.dds_ import Request_, Response_
    from unitree_sdk2py.idl.unitree_hg.msg.dds_ import LowCmd_, LowState_

    out = {}
    for t in (LowCmd_, LowState_, Request_, Response_):
        t.__idl__.populate()
        t.__idl__.fill_type_data()
        ti, tm = t.__idl__._xt_bytedata
        out[t.__name__] = hashlib.sha1(ti + tm).hexdigest()
    return out


def switcher_server():
    """The robot's motion_switcher service, on the vendor's rpc Server: CheckMode and ReleaseMode."""
    from unitree_sdk2py.rpc.server import Server

    class Switcher(Server):
        def __init__(self):
            super().__init__("motion_switcher")
            self.name, self.calls = "ai", []

        def Init(self):
            self._SetApiVersion("1.0.0.1")
            self._RegistHandler(1001, self.check, False)
            self._RegistHandler(1003, self.release, False)

        def check(self, parameter):
            self.calls.append("CheckMode")
            return 0, json.dumps({"form": "0", "name": self.name})

        def release(self, parameter):
            self.calls.append("ReleaseMode")
            self.name = ""
            return 0, ""

    s = Switcher()
    s.Init()
    s.Start(False)
    return s


def switcher_client(seconds: float) -> dict:
    """The vendor's client against a robot's service: what CheckMode said before and after ReleaseMode."""
    from unitree_sdk2py.comm.motion_switcher.motion_switcher_client import MotionSwitcherClient

    msc = MotionSwitcherClient()
    msc.SetTimeout(seconds)
    msc.Init()
    code0, before = msc.CheckMode()
    code1, _ = msc.ReleaseMode()
    code2, after = msc.CheckMode()
    return {"codes": [code0, code1, code2], "before": before, "after": after}


def main() -> None:
    mode = sys.argv[1]
    version = metadata.version("cyclonedds")
    if mode == "typeinfo":
        print(json.dumps({"cyclonedds": version, **typeinfo()}))
        return
    domain, iface, seconds = int(sys.argv[2]), sys.argv[3], float(sys.argv[4])
    from unitree_sdk2py.core.channel import ChannelFactoryInitialize, ChannelPublisher, ChannelSubscriber
    from unitree_sdk2py.idl.default import unitree_hg_msg_dds__LowState_
    from unitree_sdk2py.idl.unitree_hg.msg.dds_ import LowCmd_, LowState_
    from unitree_sdk2py.utils.crc import CRC

    ChannelFactoryInitialize(domain, iface)
    if mode == "switcher":
        print(json.dumps({"cyclonedds": version, **switcher_client(seconds)}), flush=True)
        return
    crc = CRC()
    got = {"n": 0, "crc_ok": 0, "ticks": [], "kp_max": 0.0, "mode_machine": set(), "bad": []}

    def on_cmd(m):
        got["n"] += 1
        got["crc_ok"] += int(m.crc == crc.Crc(m))
        got["mode_machine"].add(int(m.mode_machine))
        got["kp_max"] = max(got["kp_max"], max(c.kp for c in m.motor_cmd))

    def on_state(m):
        got["n"] += 1
        ok = m.crc == crc.Crc(m)
        got["crc_ok"] += int(ok)
        if not ok and len(got["bad"]) < 5:
            got["bad"].append({"tick": int(m.tick), "crc": int(m.crc), "want": int(crc.Crc(m)), "n": got["n"]})
        got["ticks"].append(int(m.tick))
        got["mode_machine"].add(int(m.mode_machine))

    if mode in ("robot", "bare"):
        service = switcher_server() if mode == "robot" else None
        sub = ChannelSubscriber("rt/lowcmd", LowCmd_)
        sub.Init(on_cmd, 10)
        pub = ChannelPublisher("rt/lowstate", LowState_)
        pub.Init()
        s = unitree_hg_msg_dds__LowState_()
        s.mode_machine = 5
        s.imu_state.quaternion = [1.0, 0.0, 0.0, 0.0]  # w first: upright
        s.imu_state.accelerometer = [0.0, 0.0, 9.81]
        t0 = time.monotonic()
        t_end, tick, sent = t0 + seconds, 0, 0
        while time.monotonic() < t_end:
            tick = max(tick + 1, int((time.monotonic() - t0) * 1000))  # the robot's tick: a ms timer, not a count
            s.tick = tick
            # a live IMU never repeats bit for bit, not even two samples apart in time (a cycle of 7 values
            # once repeated across a 380 ms stall of the runtime's loop under load, and it rightly latched)
            s.imu_state.gyroscope = [1e-7 * tick, 0.0, 0.0]
            s.crc = crc.Crc(s)
            pub.Write(s)
            sent += 1
            time.sleep(0.002)
        got["sent"] = sent
    else:
        sub = ChannelSubscriber("rt/lowstate", LowState_)
        sub.Init(on_state, 10)
        time.sleep(seconds)
    sub.Close()  # its reader thread stops: the counts below are final (no sample half counted)
    time.sleep(0.1)
    ticks = got.pop("ticks")
    got["ticks_increasing"] = all(b > a for a, b in zip(ticks, ticks[1:]))
    got["mode_machine"] = sorted(got["mode_machine"])
    if mode == "robot":
        got["switcher_calls"], got["motion_control"] = service.calls, service.name
    print(json.dumps({"cyclonedds": version, **got}), flush=True)


if __name__ == "__main__":
    main()
