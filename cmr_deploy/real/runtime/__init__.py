"""cmr-deploy's side of a robot run: its loop and state machine (loop), the safety layer every frame passes
(safety), the robot's health report (health), LowState as the observation's values (state), velocity
commands and timed scripts (commands, script) and the excitation sent in place of a policy (excite).
No simulator: this package installs and runs where the robot's software runs."""
