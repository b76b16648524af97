"""Rigid transforms as 4x4 float64 arrays (meters). Names say the frames: `obj_to_cam`, `cam_to_world`.

`a_to_b @ p_a = p_b` for homogeneous column points; `b_to_c @ a_to_b = a_to_c`.
"""

from __future__ import annotations

import numpy as np

RIGID_TOL = 1e-4


def make(R: np.ndarray, t: np.ndarray) -> np.ndarray:
    """4x4 transform from a 3x3 rotation and a 3-vector translation (meters)."""
    T = np.eye(4)
    T[:3, :3] = np.asarray(R, dtype=np.float64).reshape(3, 3)
    T[:3, 3] = np.asarray(t, dtype=np.float64).reshape(3)
    return T


def inv(T: np.ndarray) -> np.ndarray:
    """Inverse of a rigid 4x4 transform (R^T, -R^T t), exact rather than a general matrix inverse."""
    R, t = T[:3, :3], T[:3, 3]
    out = np.eye(4)
    out[:3, :3] = R.T
    out[:3, 3] = -R.T @ t
    return out


def apply(T: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Apply a 4x4 transform to Nx3 points; returns Nx3."""
    points = np.asarray(points, dtype=np.float64)
    return points @ T[:3, :3].T + T[:3, 3]


def rigid_problem(T: np.ndarray, tol: float = RIGID_TOL) -> str | None:
    """Why `T` is not a rigid 4x4 transform, or None if it is.

    Checks shape, finiteness, last row (0, 0, 0, 1), R^T R = I within `tol` and det(R) = +1 within `tol`.
    """
    T = np.asarray(T)
    if T.shape != (4, 4):
        return f"expected a 4x4 matrix, got shape {T.shape}"
    if not np.all(np.isfinite(T)):
        return "matrix has non-finite values"
    if not np.allclose(T[3], [0, 0, 0, 1], atol=tol):
        return f"last row is {T[3].tolist()}, expected [0, 0, 0, 1]"
    R = T[:3, :3]
    orth = np.abs(R.T @ R - np.eye(3)).max()
    if orth > tol:
        return f"rotation is not orthonormal (max |R^T R - I| = {orth:.2e})"
    det = np.linalg.det(R)
    if abs(det - 1.0) > tol:
        return f"rotation has determinant {det:.4f}, expected +1"
    return None


def rotation_problem(R: np.ndarray, tol: float = RIGID_TOL) -> str | None:
    """Why a 3x3 matrix is not a rotation, or None."""
    R = np.asarray(R)
    if R.shape != (3, 3):
        return f"expected a 3x3 rotation, got shape {R.shape}"
    return rigid_problem(make(R, np.zeros(3)), tol)


def orthonormalize(R: np.ndarray) -> np.ndarray:
    """Nearest rotation matrix (SVD projection), for matrices stored with few digits."""
    U, _, Vt = np.linalg.svd(R)
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(U @ Vt))])
    return U @ D @ Vt
