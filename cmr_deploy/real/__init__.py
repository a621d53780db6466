"""The robot over Unitree's DDS, in the order a frame passes: dds/ (the wire: unitree_hg records, CDR bytes, the
vendor's CRC, the DDS types and endpoints), runtime/ (cmr-deploy's loop and state machine, the safety layer,
the robot's health, LowState as the observation's values, velocity commands), emulator/ (the MuJoCo G1
behind the same wire, cmr-robot-sim), log/ (the MCAP log, read back, drawn) and identification/
(cmr-identify). No torch."""
