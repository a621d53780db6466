"""The robot's own reality gap from an excitation log: the replay and fit (identify) and what cmr-identify
writes beside its result (identify_out)."""
