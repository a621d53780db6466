"""The always-on MCAP log of a robot run (writer), read back as arrays (logread) and drawn in Rerun (log_view)."""
