"""cmr-deploy's own DDS type: the height map a mapping stack (or the emulator) publishes on
rt/heightmap. Its bytes are written and read by `wire.HEIGHT_MAP_LAYOUT`; this class only registers the
topic's type, so that other DDS programs (a ROS 2 bridge, `cyclonedds subscribe`) can match and decode it.
No `from __future__ import annotations` here: cyclonedds resolves the field types from the annotations."""

from dataclasses import dataclass

from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import float32, sequence, uint16, uint32


@dataclass
class HeightMap_(IdlStruct, typename="cmr_deploy::msg::dds_::HeightMap_"):
    tick: uint32  # the LowState tick (ms) of the pose the map was sampled at
    spacing: float32  # m between grid points
    rows: uint16  # along +x of the pelvis's heading frame, back to front
    cols: uint16  # along +y, right to left
    heights: sequence[float32]  # rows x cols, row-major: pelvis z - ground z (m)
