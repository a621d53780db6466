"""Issue #59 diagnosis: cmr-deploy's LowCmd gaps from its own log (20 s of the shipped CMR on cmr-robot-sim),
split by whether the frame closing a gap came from a policy tick.   python experiments/loop_timing/gaps_by_tick.py"""
import sys, time, subprocess, tempfile
sys.path.insert(0, "tests")
from pathlib import Path
import numpy as np
from support.dds import deploy, domain, emulator, read_log, stop
from cmr_deploy.real.log.writer import POLICY_TOPIC

d = domain()
log = Path(tempfile.mkdtemp()) / "run.mcap"
p = emulator(d, "--terrain", "flat", duration=60)
try:
    r = deploy(d, "--policy", "export/cmr_g1_29dof.onnx", "--arm", "--duration", 20, "--height-map", "flat",
               "--log", log, timeout=120)
finally:
    stop(p)
print("rc", r.returncode)
rec = read_log(log)
t = np.array([ts for ts, _ in rec["rt/lowcmd"]], np.int64)
steps = np.array([ts for ts, _ in rec[POLICY_TOPIC]], np.int64)
k = np.searchsorted(t, steps)  # the frame sent after each policy step
pol = np.zeros(len(t), bool); pol[k[k < len(t)]] = True
g = np.diff(t) / 1e6
gp, go = g[pol[1:]], g[~pol[1:]]
for name, x in (("policy-tick frames", gp), ("other frames", go), ("all", g)):
    print(f"{name}: n {x.size} p50 {np.percentile(x,50):.2f} p99 {np.percentile(x,99):.2f} p99.9 {np.percentile(x,99.9):.2f} max {x.max():.2f} ms")
print(r.stderr.splitlines()[-3:])
