"""The real robot over Unitree's DDS (planned: wire types and CRC, the MuJoCo emulator behind the same
wire, the runtime's state machine, safety, watchdog, command input, packet log). Empty so far: the
layering contract already places it above `evaluate` and beside `study`, and forbids it torch."""
