"""Terrains built into the robot's MjSpec, each with an exact, vectorized height query.

World frame: z up (m); the robot spawns at the origin on a flat square start pad of half-size `PAD`
at height 0, facing one of the four traverse directions `HEADINGS` (+x, +y, -x, -y). Every terrain
is symmetric under those quarter turns, so random commands meet its hard part whichever way the
robot walks, and a forward traverse along any of them meets the same course. The hard section ends
`GOAL` m from the origin along a traverse direction (the last stair ring, the last stone, the end of
the beam; a flat landing at height 0 lies beyond stones and beams). Heights come from the same parameters that build the
geoms, so the query is exact: bilinear on heightfields (MuJoCo's grid samples), exact on boxes.

| name            | paper | built from  | difficulty 0 -> 1                          |
|-----------------|-------|-------------|--------------------------------------------|
| flat            |       | plane       | -                                          |
| uneven          | I     | heightfield | uniform bumps +-0.02 -> +-0.08 m           |
| slope           | II    | heightfield | pyramid slope 0.05 -> 0.35 (rise/run)      |
| stairs_up       | III   | boxes       | 0.3 m treads, risers 0.04 -> 0.16 m        |
| stairs_down     | IV    | boxes       | same, descending into a pit                |
| stepping_stones | V     | boxes       | 0.5 -> 0.3 m stones, gaps 0.05 -> 0.25 m   |
| balance_beam    | VI    | boxes       | a cross of beams 0.5 -> 0.2 m wide         |

Stairs: 10 rings of 0.3 m treads end at GOAL (the top or bottom plateau beyond); stones and beams
span PAD .. GOAL over a pit, with a flat landing ring from GOAL to EXTENT.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from cmr_deploy.core.errors import CmrError

if TYPE_CHECKING:  # MuJoCo is imported where it is called: RunConfig's
    import mujoco  # readers (the commands' --help) load this module without the simulator

TERRAINS = ("flat", "uneven", "slope", "stairs_up", "stairs_down", "stepping_stones", "balance_beam")
PAPER_NAMES = dict(zip(("I", "II", "III", "IV", "V", "VI"), TERRAINS[1:]))
TERRAIN_CONTYPE = 1  # robot geoms have conaffinity 1: they touch the terrain, not each other
PAD = 1.0  # m, half-size of the flat start pad
EXTENT = 8.0  # m, half-size of the built terrain; outside it the ground is flat at the edge height
HFIELD_RES = 0.05  # m between heightfield samples
PIT_DEPTH = 0.6  # m below the pad: the floor of stepping stones and balance beam
GOAL = 4.0  # m from the origin along a traverse direction: the end of every terrain's hard section
HEADINGS = (0.0, 0.5 * math.pi, math.pi, 1.5 * math.pi)  # rad: the traverse directions (+x, +y, -x, -y)
RGBA = (0.42, 0.45, 0.5, 1.0)


def _lerp(d: float, lo: float, hi: float) -> float:
    return lo + (hi - lo) * d


def bilinear(grid: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Bilinear interpolation of grid[row, col] at fractional column u and row v (clipped to the grid)."""
    nr, nc = grid.shape[0] - 1, grid.shape[1] - 1
    u, v = np.clip(u, 0, nc), np.clip(v, 0, nr)
    i0 = np.minimum(np.floor(v).astype(int), nr - 1)
    j0 = np.minimum(np.floor(u).astype(int), nc - 1)
    fv, fu = v - i0, u - j0
    return (
        grid[i0, j0] * (1 - fu) * (1 - fv)
        + grid[i0, j0 + 1] * fu * (1 - fv)
        + grid[i0 + 1, j0] * (1 - fu) * fv
        + grid[i0 + 1, j0 + 1] * fu * fv
    )


def _cheb(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Chebyshev distance from the origin (square rings around the pad)."""
    return np.maximum(np.abs(x), np.abs(y))


@dataclass
class Terrain:
    """Base class: a plane at `floor` (m) plus whatever a subclass adds."""

    name: str = "flat"
    difficulty: float = 0.0
    seed: int = 0
    floor: float = 0.0
    boxes: list[tuple[np.ndarray, np.ndarray]] = field(default_factory=list)  # (center, half-size)

    def build(self) -> None:
        """Compute the geometry (called once by make_terrain)."""

    def add_to(self, spec: mujoco.MjSpec) -> None:
        """Add the terrain's geoms to the world body of `spec`."""
        import mujoco

        self._geom(spec, "terrain_floor", mujoco.mjtGeom.mjGEOM_PLANE, [0.0, 0.0, self.floor], [0.0, 0.0, 0.05])
        for i, (c, h) in enumerate(self.boxes):
            self._geom(spec, f"terrain_box{i}", mujoco.mjtGeom.mjGEOM_BOX, c, h)

    @staticmethod
    def _geom(spec, name, gtype, pos, size, **kw):
        g = spec.worldbody.add_geom()
        g.name, g.type, g.pos, g.size = name, gtype, list(pos), list(size)
        g.contype, g.conaffinity, g.rgba = TERRAIN_CONTYPE, 0, list(RGBA)
        for k, v in kw.items():
            setattr(g, k, v)
        return g

    def height_at(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Terrain height (m, world z) at world (x, y), vectorized: the highest box top over the point,
        else the floor. (Subclasses replace this generic O(points x boxes) query with a closed form.)"""
        if not self.boxes:
            return np.full(np.shape(x), self.floor)
        x, y = np.broadcast_arrays(np.asarray(x, float), np.asarray(y, float))
        c = np.array([b[0] for b in self.boxes])
        e = np.array([b[1] for b in self.boxes])
        over = (np.abs(x[..., None] - c[:, 0]) <= e[:, 0]) & (np.abs(y[..., None] - c[:, 1]) <= e[:, 1])
        tops = np.where(over, c[:, 2] + e[:, 2], -np.inf).max(axis=-1)
        return np.maximum(self.floor, tops)

    def height_at_point(self, x: float, y: float) -> float:
        """Terrain height (m) at one world point (the per-step fall check; scalar fast paths below)."""
        if not self.boxes:
            return self.floor
        return float(self.height_at(np.array([x]), np.array([y]))[0])


@dataclass
class HeightfieldTerrain(Terrain):
    """A square heightfield of side 2 * EXTENT, samples every HFIELD_RES m; heights in `grid` (m)."""

    grid: np.ndarray = field(default_factory=lambda: np.zeros((2, 2)))  # [row = y, col = x]

    def heights(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """The terrain's own height function, sampled onto the grid at build time."""
        raise NotImplementedError

    def build(self) -> None:
        n = int(round(2 * EXTENT / HFIELD_RES)) + 1
        axis = np.linspace(-EXTENT, EXTENT, n)
        gx, gy = np.meshgrid(axis, axis)  # rows along y, columns along x (MuJoCo's layout)
        self.grid = self.heights(gx, gy)
        self.floor = float(self.grid.min())

    def add_to(self, spec: mujoco.MjSpec) -> None:
        import mujoco

        lo, hi = float(self.grid.min()), float(self.grid.max())
        span = max(hi - lo, 1e-6)
        hf = spec.add_hfield()
        hf.name = "terrain_hfield"
        hf.nrow, hf.ncol = self.grid.shape
        hf.size = [EXTENT, EXTENT, span, 0.1]  # (radius x, radius y, elevation range, base depth)
        hf.userdata = ((self.grid - lo) / span).astype(np.float32).ravel().tolist()
        self._geom(spec, "terrain_hfield", mujoco.mjtGeom.mjGEOM_HFIELD, [0.0, 0.0, lo], [0, 0, 0], hfieldname=hf.name)
        self._geom(spec, "terrain_floor", mujoco.mjtGeom.mjGEOM_PLANE, [0.0, 0.0, self.floor], [0.0, 0.0, 0.05])

    def height_at(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Bilinear interpolation of the grid samples; the floor plane outside the field.

        MuJoCo's collision surface splits each 5 cm cell into two triangles: inside a cell whose four
        corners are not coplanar the two surfaces differ by a fraction of the corners' spread.
        """
        x, y = np.broadcast_arrays(np.asarray(x, float), np.asarray(y, float))
        inside = (np.abs(x) <= EXTENT) & (np.abs(y) <= EXTENT)
        h = bilinear(self.grid, (x + EXTENT) / HFIELD_RES, (y + EXTENT) / HFIELD_RES)
        return np.where(inside, h, self.floor)

    def height_at_point(self, x: float, y: float) -> float:
        if abs(x) > EXTENT or abs(y) > EXTENT:
            return self.floor
        n = self.grid.shape[0] - 1
        u, v = (x + EXTENT) / HFIELD_RES, (y + EXTENT) / HFIELD_RES
        j, i = min(int(u), n - 1), min(int(v), n - 1)
        fu, fv = u - j, v - i
        g = self.grid
        return float(
            (g[i, j] * (1 - fu) + g[i, j + 1] * fu) * (1 - fv) + (g[i + 1, j] * (1 - fu) + g[i + 1, j + 1] * fu) * fv
        )


@dataclass
class Uneven(HeightfieldTerrain):
    """Random uniform bumps: heights drawn on a 0.2 m lattice, interpolated, flat start pad."""

    def heights(self, x, y):
        amp = _lerp(self.difficulty, 0.02, 0.08)
        rng = np.random.default_rng(np.random.SeedSequence([self.seed, 0x7E55]))
        coarse_n = int(round(2 * EXTENT / 0.2)) + 1
        coarse = rng.uniform(-amp, amp, size=(coarse_n, coarse_n))
        coarse = np.round(coarse / 0.005) * 0.005  # 5 mm steps, as legged-robot terrains do
        sub = bilinear(coarse, (x + EXTENT) / 0.2, (y + EXTENT) / 0.2)
        pad = _cheb(x, y) <= PAD
        return np.where(pad, 0.0, sub)


@dataclass
class Slope(HeightfieldTerrain):
    """A square pyramid rising from the pad edge at `grade` (rise over run)."""

    def heights(self, x, y):
        grade = _lerp(self.difficulty, 0.05, 0.35)
        return grade * np.maximum(_cheb(x, y) - PAD, 0.0)


def _ring_boxes(inner: float, outer: float, z_lo: float, z_hi: float) -> list[tuple[np.ndarray, np.ndarray]]:
    """Four axis-aligned boxes filling the square ring inner <= cheb(x, y) <= outer, from z_lo to z_hi."""
    hz, cz = (z_hi - z_lo) / 2, (z_hi + z_lo) / 2
    w, m = (outer - inner) / 2, (outer + inner) / 2
    return [
        (np.array([m, 0.0, cz]), np.array([w, outer, hz])),
        (np.array([-m, 0.0, cz]), np.array([w, outer, hz])),
        (np.array([0.0, m, cz]), np.array([inner, w, hz])),
        (np.array([0.0, -m, cz]), np.array([inner, w, hz])),
    ]


@dataclass
class Stairs(Terrain):
    """Square stairs around the pad: ring k (k = 1..n) of tread width `tread` at height +-k * riser."""

    up: bool = True
    tread: float = 0.3
    riser: float = 0.1
    n: int = 10

    def build(self) -> None:
        self.riser = _lerp(self.difficulty, 0.04, 0.16)
        sign = 1.0 if self.up else -1.0
        bottom = -self.n * self.riser - 0.1 if not self.up else 0.0
        self.floor = bottom if not self.up else 0.0
        self.boxes = []
        if not self.up:  # the pad itself stands on the pit floor
            self.boxes.append((np.array([0.0, 0.0, (bottom + 0.0) / 2]), np.array([PAD, PAD, -bottom / 2])))
        for k in range(1, self.n + 1):
            inner = PAD + (k - 1) * self.tread
            outer = PAD + k * self.tread if k < self.n else EXTENT
            top = sign * k * self.riser
            if self.up:
                self.boxes += _ring_boxes(inner, outer, 0.0, top)
            else:
                self.boxes += _ring_boxes(inner, outer, bottom, top)

    def height_at(self, x, y):
        d = _cheb(np.asarray(x, float), np.asarray(y, float))
        k = np.clip(np.ceil((d - PAD) / self.tread), 0, self.n)
        h = (1.0 if self.up else -1.0) * k * self.riser
        return np.where(d > EXTENT, self.floor, h)

    def height_at_point(self, x: float, y: float) -> float:
        d = max(abs(x), abs(y))
        if d > EXTENT:
            return self.floor
        k = min(max(math.ceil((d - PAD) / self.tread), 0), self.n)
        return (1.0 if self.up else -1.0) * k * self.riser


@dataclass
class SteppingStones(Terrain):
    """Square stones on a regular lattice over a pit; the pad in the middle."""

    stone: float = 0.5
    gap: float = 0.1

    def build(self) -> None:
        self.stone = _lerp(self.difficulty, 0.5, 0.3)
        self.gap = _lerp(self.difficulty, 0.05, 0.25)
        self.floor = -PIT_DEPTH
        pitch = self.stone + self.gap
        h = PIT_DEPTH / 2
        self.boxes = [(np.array([0.0, 0.0, -h]), np.array([PAD, PAD, h]))]
        n = self._n()
        for i in range(-n, n + 1):
            for j in range(-n, n + 1):
                cx, cy = i * pitch, j * pitch
                if max(abs(cx), abs(cy)) + self.stone / 2 <= PAD:  # under the pad already
                    continue
                self.boxes.append((np.array([cx, cy, -h]), np.array([self.stone / 2, self.stone / 2, h])))
        self.boxes += _ring_boxes(GOAL, EXTENT, -PIT_DEPTH, 0.0)  # the landing

    def _n(self) -> int:
        """Stones per half-axis: the lattice rows whose stones lie within GOAL."""
        return int((GOAL - self.stone / 2) / (self.stone + self.gap))

    def height_at(self, x, y):
        x, y = np.asarray(x, float), np.asarray(y, float)
        pitch = self.stone + self.gap
        n = self._n()
        ix, iy = np.round(x / pitch), np.round(y / pitch)
        on = (np.abs(x - ix * pitch) <= self.stone / 2) & (np.abs(y - iy * pitch) <= self.stone / 2)
        on &= (np.abs(ix) <= n) & (np.abs(iy) <= n)
        d = _cheb(x, y)
        flat = (d <= PAD) | ((d >= GOAL) & (d <= EXTENT))
        return np.where(on | flat, 0.0, -PIT_DEPTH)

    def height_at_point(self, x: float, y: float) -> float:
        d = max(abs(x), abs(y))
        if d <= PAD or GOAL <= d <= EXTENT:
            return 0.0
        pitch = self.stone + self.gap
        n = self._n()
        ix, iy = round(x / pitch), round(y / pitch)
        on = abs(x - ix * pitch) <= self.stone / 2 and abs(y - iy * pitch) <= self.stone / 2
        return 0.0 if on and abs(ix) <= n and abs(iy) <= n else -PIT_DEPTH


@dataclass
class BalanceBeam(Terrain):
    """Four beams of width `width` along +-x and +-y from the pad, over a pit."""

    width: float = 0.4

    def build(self) -> None:
        self.width = _lerp(self.difficulty, 0.5, 0.2)
        self.floor = -PIT_DEPTH
        h, half = PIT_DEPTH / 2, (GOAL - PAD) / 2
        mid = PAD + half
        w = self.width / 2
        self.boxes = [
            (np.array([0.0, 0.0, -h]), np.array([PAD, PAD, h])),
            (np.array([mid, 0.0, -h]), np.array([half, w, h])),
            (np.array([-mid, 0.0, -h]), np.array([half, w, h])),
            (np.array([0.0, mid, -h]), np.array([w, half, h])),
            (np.array([0.0, -mid, -h]), np.array([w, half, h])),
            *_ring_boxes(GOAL, EXTENT, -PIT_DEPTH, 0.0),  # the landing
        ]

    def height_at(self, x, y):
        x, y = np.asarray(x, float), np.asarray(y, float)
        w = self.width / 2
        d = _cheb(x, y)
        on = (d <= PAD) | ((d >= GOAL) & (d <= EXTENT)) | (((np.abs(y) <= w) | (np.abs(x) <= w)) & (d <= GOAL))
        return np.where(on, 0.0, -PIT_DEPTH)

    def height_at_point(self, x: float, y: float) -> float:
        d, w = max(abs(x), abs(y)), self.width / 2
        on = d <= PAD or GOAL <= d <= EXTENT or (d <= GOAL and (abs(x) <= w or abs(y) <= w))
        return 0.0 if on else -PIT_DEPTH


def make_terrain(name: str = "flat", difficulty: float = 0.5, seed: int = 0) -> Terrain:
    """The terrain called `name` (one of TERRAINS, or the paper's I..VI), built deterministically."""
    name = PAPER_NAMES.get(name, name)
    if name not in TERRAINS:
        raise CmrError(f"unknown terrain '{name}' (known: {', '.join(TERRAINS)}, or I..VI)")
    if not 0.0 <= difficulty <= 1.0:
        raise CmrError(f"terrain difficulty must be in [0, 1], found {difficulty}")
    cls = {
        "flat": Terrain,
        "uneven": Uneven,
        "slope": Slope,
        "stairs_up": Stairs,
        "stairs_down": Stairs,
        "stepping_stones": SteppingStones,
        "balance_beam": BalanceBeam,
    }[name]
    kw = {"up": name == "stairs_up"} if cls is Stairs else {}
    t = cls(name=name, difficulty=difficulty, seed=seed, **kw)
    t.build()
    return t
