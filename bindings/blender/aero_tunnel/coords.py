"""Blender ↔ aero coordinates.

aero: x along the flow (the car's front at low x), y across, z up, metres. Blender: z up and,
by convention, a vehicle faces −Y. The forward axis is a setting; the flow runs opposite to it.
"""

import numpy as np

#: Forward axis name → unit vector in Blender coordinates.
FORWARD = {
    "NEG_Y": (0.0, -1.0, 0.0),
    "POS_Y": (0.0, 1.0, 0.0),
    "NEG_X": (-1.0, 0.0, 0.0),
    "POS_X": (1.0, 0.0, 0.0),
}


def basis(forward: str) -> np.ndarray:
    """Rows = aero x, y, z axes expressed in Blender coordinates (a rotation about z)."""
    f = np.array(FORWARD[forward])
    x = -f  # flow direction
    z = np.array([0.0, 0.0, 1.0])
    y = np.cross(z, x)
    return np.stack([x, y, z])


def to_aero(points: np.ndarray, forward: str) -> np.ndarray:
    """Blender world points (n, 3) → aero coordinates (n, 3), float32."""
    return (np.asarray(points, dtype=np.float64) @ basis(forward).T).astype(np.float32)


def to_blender(points: np.ndarray, forward: str) -> np.ndarray:
    """aero points (n, 3) → Blender coordinates (n, 3)."""
    return (np.asarray(points, dtype=np.float64) @ basis(forward)).astype(np.float32)
