"""A G1 behind the robot's wire for rehearsing cmr-deploy with no robot: the MuJoCo emulator (robot), its
gantry (gantry), wireless remote (remote), faults (faults), motion control (motion_service), window
(window: --viewer), and the excitation run stepped in-process without DDS (rehearse)."""
