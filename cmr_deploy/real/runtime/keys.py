"""A terminal's keys as the remote's buttons, for a run attended at a keyboard."""

from __future__ import annotations

import sys


class Keys:
    """Keys on a terminal as the remote's buttons (s = start, a = A, b = B, q = select); nothing when stdin
    is not a terminal (the policy never starts because input happened to be piped)."""

    MAP = {"s": "start", "a": "A", "b": "B", "q": "select"}

    def __init__(self, enabled: bool):
        self.fd = None
        if enabled and sys.stdin.isatty():
            import termios
            import tty

            self.fd = sys.stdin.fileno()
            self.saved = termios.tcgetattr(self.fd)
            tty.setcbreak(self.fd)

    def pressed(self) -> set[str]:
        if self.fd is None:
            return set()
        import os
        import select

        out = set()
        while select.select([self.fd], [], [], 0)[0]:
            out.add(self.MAP.get(os.read(self.fd, 1).decode(errors="ignore").lower(), ""))
        return out - {""}

    def close(self) -> None:
        if self.fd is not None:
            import termios

            termios.tcsetattr(self.fd, termios.TCSADRAIN, self.saved)
