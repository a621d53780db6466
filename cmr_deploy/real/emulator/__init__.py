"""A G1 behind the robot's wire for rehearsing cmr-deploy with no robot: the MuJoCo emulator (robot) and the
excitation run stepped in-process without DDS (rehearse)."""
