"""The residual channels' names, units and one-line descriptions (the channels themselves:
channels.py): a manipulator joint's channel is named after the joint (the CAT's ``arm``), the
others are fixed names no joint may take (geometry.py checks it)."""
from __future__ import annotations

CHANNELS = {
    "traction": ("N", "Σ wheel traction (τ − ID)/r minus the base rows' contact force along x1"),
    "lateral": ("N", "lateral force of the sliding axles (yaw balance) minus μ Σ N ŝ_y"),
    "rolling": ("m/s", "longitudinal slip velocity of the gripping wheels (rolling without slip)"),
    "contact_height": ("m", "wheel-bottom height above the model's ground"),
    "imu_x": ("m/s^2", "IMU specific force minus v̇ + ω×v − g (x1)"),
    "imu_y": ("m/s^2", "IMU specific force minus v̇ + ω×v − g (y1)"),
    "imu_z": ("m/s^2", "IMU specific force minus v̇ + ω×v − g (z1)"),
}


def describe(channel: str) -> str:
    """What a channel is: CHANNELS' entry, or a manipulator joint's channel (named after it)."""
    if channel in CHANNELS:
        return CHANNELS[channel][1]
    return f"joint {channel}: applied torque (force, prismatic) minus inverse dynamics"


def unit_of(channel: str, geom: "Geometry | None" = None) -> str:
    """The channel's unit (a prismatic joint's channel is in N)."""
    if geom is not None and channel in geom.joints:
        return joint_unit(geom, geom.joints.index(channel))
    return CHANNELS[channel][0] if channel in CHANNELS else "N m"


def joint_unit(g: "Geometry", k: int) -> str:
    return "N" if g.prismatic[k] else "N m"


CONTACT_CHANNELS = ("traction", "lateral", "rolling", "contact_height")
