"""The robot over Unitree's DDS: the wire (unitree_hg records, CDR bytes, the vendor's CRC), DDS endpoints,
the MuJoCo emulator behind the same wire (cmr-robot-sim), LowState as the observation's values, the
safety layer, velocity commands, the MCAP log, and cmr-deploy's loop and state machine. No torch."""
