"""Where a formation's slots are: one deterministic function every node applies alike.

A PLAN carries the formation's parameters, not its targets, so every node must compute the same
targets from them; `formation_targets` is that function, built on uwbswarm.formation.shapes (the
slots) and placement (the turn about the vertical). Headings here are compass headings, degrees
clockwise from north, as the operator gives them; the formation package's are counter-clockwise
from east (ENU yaw), so heading 0 points the shape's x axis north.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from uwbswarm_protocol import CommandKind

from uwbswarm.daemon.commands import (
    MAX_ALTITUDE_M,
    MIN_ALTITUDE_M,
    SHAPE_CODES,
    Command,
    decode_command,
    encode_body,
)
from uwbswarm.formation.placement import place
from uwbswarm.formation.shapes import make_shape


def enu_yaw_rad(heading_deg: float) -> float:
    """The formation package's heading (counter-clockwise from east) for a compass heading."""
    return math.radians(90.0 - heading_deg)


def formation_targets(shape: str, n: int, spacing_m: float, centre_enu_m: ArrayLike,
                      heading_deg: float) -> NDArray[np.float64]:
    """(n, 3) ENU targets: the slots of `shape` for n drones (uwbswarm.formation.shapes, centred
    on their centroid), turned so the shape's x axis points at compass `heading_deg`, centred
    on `centre_enu_m` (east, north, up; up is the formation's altitude). Raises
    uwbswarm.formation.PlanningError when the shape cannot take n drones."""
    if shape not in SHAPE_CODES:
        raise ValueError(f"shape must be one of {', '.join(SHAPE_CODES)}, got {shape!r}")
    centre = np.asarray(centre_enu_m, dtype=float).ravel()
    if centre.shape != (3,) or not np.all(np.isfinite(centre)):
        raise ValueError(f"centre_enu_m must be 3 finite numbers, got {centre_enu_m!r}")
    offsets = make_shape(shape, int(n), spacing_m).offsets_m
    return place(offsets, centre, enu_yaw_rad(heading_deg))


def shape_for_count(shape: str, n: int) -> str:
    """The shape a formation keeps when its drone count changes: "pair" and "single" take
    exactly 2 and 1 drones, so they continue as the polygon, whose degenerate cases they are
    (polygon of 2 is the pair, of 1 the single drone); the others take any count."""
    if (shape == "pair" and n != 2) or (shape == "single" and n != 1):
        return "polygon"
    return shape


@dataclass(frozen=True)
class Formation:
    """The active formation: shape, spacing, centre (east, north, up = altitude), compass
    heading. Built from commands, its values are on the body's grid (cm, dm, 0.01 deg), so what
    a node computes from its copy is what every other node computes from the PLAN."""

    shape: str
    spacing_m: float
    centre_enu_m: tuple[float, float, float]
    heading_deg: float

    @property
    def altitude_m(self) -> float:
        return self.centre_enu_m[2]

    def fields(self) -> dict[str, Any]:
        """As commands.encode_body takes them (FORM and PLAN)."""
        return {"shape": self.shape, "spacing_m": self.spacing_m, "altitude_m": self.altitude_m,
                "centre_enu_m": self.centre_enu_m, "heading_deg": self.heading_deg}

    @classmethod
    def from_command(cls, command: Command) -> Formation:
        """The formation of a decoded FORM or PLAN command."""
        if command.shape is None or command.spacing_m is None or command.centre_enu_m is None \
                or command.heading_deg is None:
            raise ValueError(f"a {command.kind.name.lower()} command carries no formation")
        return cls(command.shape, command.spacing_m, command.centre_enu_m, command.heading_deg)

    def on_grid(self) -> Formation:
        """The same formation rounded to the body's resolution (raises CommandError, naming the
        field, when a value does not fit the body)."""
        body = encode_body(CommandKind.FORM, **self.fields())
        return Formation.from_command(decode_command(CommandKind.FORM, 0, 0, body))

    def moved(self, by_enu_m: ArrayLike) -> Formation:
        by = np.asarray(by_enu_m, dtype=float).ravel()
        if by.shape == (2,):
            by = np.append(by, 0.0)
        centre = np.asarray(self.centre_enu_m) + by
        if not MIN_ALTITUDE_M <= centre[2] <= MAX_ALTITUDE_M:
            raise ValueError(f"the formation's centre would be at altitude {centre[2]:g} m, outside "
                             f"{MIN_ALTITUDE_M:g}..{MAX_ALTITUDE_M:g} m")
        return replace(self, centre_enu_m=(float(centre[0]), float(centre[1]), float(centre[2]))).on_grid()

    def turned(self, by_deg: float) -> Formation:
        """Turned about its centre, clockwise seen from above (compass headings grow)."""
        return replace(self, heading_deg=(self.heading_deg + by_deg) % 360.0).on_grid()

    def with_shape(self, shape: str) -> Formation:
        return replace(self, shape=shape)

    def targets_enu_m(self, n: int) -> NDArray[np.float64]:
        return formation_targets(self.shape, n, self.spacing_m, self.centre_enu_m, self.heading_deg)
