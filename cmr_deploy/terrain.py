"""Terrains added to the robot's MjSpec, with an exact height query for sensing and fall checks.

World frame: z up, the robot starts at the origin facing +x.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

TERRAINS = ("flat",)
TERRAIN_CONTYPE = 1  # robot geoms have conaffinity 1: they touch the terrain, not each other


@dataclass
class Terrain:
    """A flat ground plane at z = 0."""

    name: str = "flat"
    difficulty: float = 0.0
    seed: int = 0

    def add_to(self, spec: mujoco.MjSpec) -> None:
        g = spec.worldbody.add_geom()
        g.name = "terrain_floor"
        g.type = mujoco.mjtGeom.mjGEOM_PLANE
        g.size = [0.0, 0.0, 0.05]
        g.contype = TERRAIN_CONTYPE
        g.conaffinity = 0
        g.rgba = [0.35, 0.4, 0.45, 1.0]

    def height_at(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Terrain height (m, world z) at world (x, y), vectorized."""
        return np.zeros(np.broadcast(x, y).shape)

    def height_at_point(self, x: float, y: float) -> float:
        """Terrain height (m) at one world point (the per-step fall check)."""
        return 0.0


def make_terrain(name: str = "flat", difficulty: float = 0.0, seed: int = 0) -> Terrain:
    """The terrain called `name` (one of TERRAINS)."""
    from cmr_deploy.errors import CmrError

    if name not in TERRAINS:
        raise CmrError(f"unknown terrain '{name}' (known: {', '.join(TERRAINS)})")
    return Terrain(name=name, difficulty=difficulty, seed=seed)
