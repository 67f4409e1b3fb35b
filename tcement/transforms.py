"""Vectors and rotations given by users, checked and made numpy (no Taichi): shared by the scene
builder, the mesh filler, the atoms and the camera."""

from __future__ import annotations

import numpy as np


def as_vec3(value, what: str, unit: str = "") -> np.ndarray:
    """``value`` as a finite float64 3-vector, or a ValueError naming ``what``."""
    unit = f" ({unit})" if unit else ""
    try:
        arr = np.asarray(value, dtype=np.float64).reshape(3)
    except (TypeError, ValueError):
        raise ValueError(f"{what} must be a 3-vector of numbers{unit}, got {value!r}") from None
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{what} must be finite, got {value!r}")
    return arr


def rotation_matrix(rotation) -> np.ndarray:
    """3x3 rotation from None (identity), a 3x3 proper rotation matrix, or a rotation vector
    (axis * angle, rad)."""
    if rotation is None:
        return np.eye(3)
    try:
        r = np.asarray(rotation, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"rotation must be a 3x3 matrix or a rotation vector, got {rotation!r}") from None
    if not np.all(np.isfinite(r)):
        raise ValueError(f"rotation must be finite, got {rotation!r}")
    if r.shape == (3,):
        th = float(np.linalg.norm(r))
        if th == 0:
            return np.eye(3)
        k = r / th
        K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
        return np.eye(3) + np.sin(th) * K + (1 - np.cos(th)) * (K @ K)
    if r.shape == (3, 3):
        if not np.allclose(r @ r.T, np.eye(3), atol=1e-8) or np.linalg.det(r) < 0:
            raise ValueError("rotation matrix must be proper (R R^T = I, det R = +1)")
        return r
    raise ValueError(f"rotation must be a 3x3 matrix or a rotation vector, got shape {r.shape}")
