"""cmr-deploy: sim-to-sim transfer and deployment runtime for humanoid locomotion policies."""

__version__ = "0.1.0"
