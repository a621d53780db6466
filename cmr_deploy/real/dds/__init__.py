"""The G1's wire and its transport: unitree_hg LowState_/LowCmd_ as numpy records with their CDR bytes and CRC
(wire), their DDS types as the robot declares them (idl), and the Cyclone DDS endpoints (endpoints)."""
