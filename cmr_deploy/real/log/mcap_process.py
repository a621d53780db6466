"""The log's writer process (`python -m cmr_deploy.real.log.mcap_process PATH`): reads `writer.RunLog`'s
frames from stdin until it closes, writes them to PATH as MCAP (zstd chunks of CHUNK bytes), notes where
LowState ticks are missing (`log_gap` events), and prints one JSON line: its report. Signals are the
run's business: it ignores SIGINT and SIGTERM and ends at end of input, which also comes when the run
dies, so that a log always gets its footer unless the disk is full. A write error (a full disk, a file
size limit) stops the writing, not the reading: the run never blocks on a log that cannot grow."""

from __future__ import annotations

import json
import os
import signal
import struct
import sys
from pathlib import Path

from mcap.writer import Writer

from cmr_deploy.core.fileio import AtomicOutput
from cmr_deploy.real.log.writer import HEADER, IDL, SCHEMAS, TOPICS

CHUNK = 256 * 1024  # bytes of messages per MCAP chunk: a full disk loses at most the chunk being written
TICK_AT = 16  # LowState_'s uint32 tick in its CDR: after encapsulation 4, version 8, mode_pr, mode_machine, pad 2
GAP_MS = 3  # LowState comes every 2 ms of tick: more between two logged ones is a gap
MAX_GAP_EVENTS = 1000  # beyond it gaps are only counted


class McapOut:
    def __init__(self, path: Path):
        self.out = AtomicOutput(path)  # renamed in finish(), whole or cut: a cut log reads to its last chunk
        self.path, self.tmp = path, self.out.tmp
        self.f = open(self.tmp, "wb")  # noqa: SIM115 - closed in finish()
        self.w = Writer(self.f, chunk_size=CHUNK)
        self.w.start(profile="", library="cmr-deploy")
        self.channels = []
        for topic, schema in zip(TOPICS, SCHEMAS, strict=True):
            if topic == "events":
                sid = self.w.register_schema(schema, "jsonschema", json.dumps({"type": "object"}).encode())
            else:
                sid = self.w.register_schema(schema, "omgidl", IDL.encode())
            self.channels.append(self.w.register_channel(topic, "json" if topic == "events" else "cdr", sid))
        self.error: str | None = None
        self.written = 0
        self.last_tick: int | None = None
        self.gaps = self.missing_ms = 0

    def add(self, channel: int, data: bytes, t_ns: int) -> None:
        if self.error is not None:
            return
        try:
            self.w.add_message(self.channels[channel], log_time=t_ns, data=data, publish_time=t_ns)
            self.written += 1
        except OSError as e:  # ENOSPC, EFBIG (RLIMIT_FSIZE): stop writing, keep reading
            self.error = f"{type(e).__name__}: {e.strerror or e}"
            return
        if channel == 0 and len(data) >= TICK_AT + 4:
            self._gap(struct.unpack_from("<I", data, TICK_AT)[0], t_ns)

    def _gap(self, tick: int, t_ns: int) -> None:
        """A `log_gap` event where the logged LowState's tick jumps (lost on the wire, in the reader's queue
        during a stall, or dropped on the pipe: the log cannot tell which, and says it has no record)."""
        last, self.last_tick = self.last_tick, tick
        if last is None or not GAP_MS < (tick - last) % 2**32 < 2**31:
            return
        self.gaps += 1
        self.missing_ms += (tick - last) % 2**32
        if self.gaps <= MAX_GAP_EVENTS:
            ev = {"t_ns": t_ns, "kind": "log_gap", "topic": "rt/lowstate", "after_tick": last, "tick": tick}
            self.add(2, json.dumps(ev).encode(), t_ns)

    def finish(self) -> dict:
        """The footer (unless writing failed), the file under its name, the report."""
        try:
            if self.error is None:
                self.w.finish()
            self.f.close()
        except OSError as e:
            self.error = self.error or f"{type(e).__name__}: {e.strerror or e}"
        self.out.commit()
        return {"complete": self.error is None, "error": self.error, "written": self.written,
                "lowstate_gaps": self.gaps, "lowstate_gap_ms": self.missing_ms}


def frames(fd: int):
    """(channel, payload, t_ns) of each whole frame read from `fd` until end of input."""
    buf = bytearray()
    while chunk := os.read(fd, 1 << 20):
        buf += chunk
        at = 0
        while len(buf) - at >= HEADER.size:
            channel, n, t_ns = HEADER.unpack_from(buf, at)
            if len(buf) - at - HEADER.size < n:
                break
            yield channel, bytes(buf[at + HEADER.size : at + HEADER.size + n]), t_ns
            at += HEADER.size + n
        del buf[:at]


def main() -> None:
    for s in (signal.SIGINT, signal.SIGTERM):
        signal.signal(s, signal.SIG_IGN)
    try:
        out = McapOut(Path(sys.argv[1]))
    except OSError as e:
        print(f"{type(e).__name__}: {e.strerror or e}", flush=True)
        sys.exit(2)
    print("ready", flush=True)
    for channel, data, t_ns in frames(sys.stdin.fileno()):
        if 0 <= channel < len(TOPICS):
            out.add(channel, data, t_ns)
    report = out.finish()
    try:
        print(json.dumps(report), flush=True)
    except BrokenPipeError:  # the run is gone (it died, or ended before closing its log): the file is written
        pass


if __name__ == "__main__":
    main()
