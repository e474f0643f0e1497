"""Rotations and quaternions: the one place they are converted, on SciPy's ``Rotation``.

**The convention.** A quaternion is ``(x, y, z, w)``: scalar last, unit length, ``w >= 0``
(:data:`Quaternion`). It is SciPy's order, ROS's and Foxglove's, and that of every
``orientation_xyzw`` in skelgrasp. MuJoCo stores ``(w, x, y, z)``: the simulator converts
with :func:`to_mujoco` and :func:`from_mujoco` where it reads or writes MuJoCo's state, and
nowhere else.

Two conversions are written out rather than left to ``Rotation``, and say why:
:func:`rotation_matrix` and :func:`random_quaternion` give the bits the simulator's recorded
seeds and the detector's recorded grasps were made with (``Rotation.as_matrix`` and
``Rotation.random`` differ in the last bits, or draw other numbers).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.spatial.transform import Rotation

Quaternion = tuple[float, float, float, float]
"""A rotation as ``(x, y, z, w)``, unit length, ``w >= 0``."""


def quaternion(rotation: np.ndarray) -> Quaternion:
    """The quaternion of a rotation matrix.

    Parameters
    ----------
    rotation
        ``(3, 3)`` rotation matrix (orthonormal, determinant +1).

    Returns
    -------
    Quaternion
        ``(x, y, z, w)`` with ``w >= 0``.
    """
    quat = Rotation.from_matrix(rotation).as_quat(canonical=True)
    return (float(quat[0]), float(quat[1]), float(quat[2]), float(quat[3]))


def rotation_matrix(quat: Sequence[float]) -> np.ndarray:
    """The ``(3, 3)`` rotation matrix of a unit quaternion ``(x, y, z, w)``.

    Its columns are the rotated frame's x, y and z axes. Written out, not
    ``Rotation.from_quat(quat).as_matrix()``: that renormalises and sums in another order,
    which moves the last bits of a grasp's axes, and with them the simulator's recorded
    runs and the detector's recorded grasps.
    """
    x, y, z, w = quat
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def yaw_quaternion(yaw_rad: float) -> Quaternion:
    """The quaternion of a rotation by ``yaw_rad`` (radians) about the z axis, ``w >= 0``."""
    quat = Rotation.from_euler("z", yaw_rad).as_quat(canonical=True)
    return (float(quat[0]), float(quat[1]), float(quat[2]), float(quat[3]))


def compose(rotation: np.ndarray, quat: Sequence[float]) -> Quaternion:
    """The quaternion of ``rotation`` applied after ``quat``.

    A frame's orientation ``quat`` in frame A, seen from frame B where A's rotation is
    ``rotation``.

    Parameters
    ----------
    rotation : (3, 3) float array
        A's rotation in B (orthonormal, determinant +1).
    quat : (4,) float sequence
        The frame's orientation in A, ``(x, y, z, w)``, unit length.

    Returns
    -------
    Quaternion
        The frame's orientation in B, ``(x, y, z, w)`` with ``w >= 0``.
    """
    combined = (Rotation.from_matrix(rotation) * Rotation.from_quat(quat)).as_quat(
        canonical=True)
    return (float(combined[0]), float(combined[1]), float(combined[2]), float(combined[3]))


def random_quaternion(rng: np.random.Generator) -> Quaternion:
    """A uniformly random orientation, from three draws of ``rng``.

    Shoemake's method, as the simulator's scenes have always drawn it: their seeds repeat
    only with these draws.

    Parameters
    ----------
    rng : numpy.random.Generator
        The source of the three uniform draws.

    Returns
    -------
    Quaternion
        ``(x, y, z, w)``, unit length, ``w >= 0``.
    """
    u1, u2, u3 = rng.random(3)
    a, b = np.sqrt(1 - u1), np.sqrt(u1)
    x, y = a * np.sin(2 * np.pi * u2), a * np.cos(2 * np.pi * u2)
    z, w = b * np.sin(2 * np.pi * u3), b * np.cos(2 * np.pi * u3)
    if w < 0:
        x, y, z, w = -x, -y, -z, -w
    return (float(x), float(y), float(z), float(w))


def to_mujoco(quat: Sequence[float]) -> np.ndarray:
    """``(x, y, z, w)`` in MuJoCo's order, ``(w, x, y, z)``, as a ``(4,)`` float array."""
    x, y, z, w = quat
    return np.array([w, x, y, z], dtype=float)


def from_mujoco(quat_wxyz: Sequence[float]) -> Quaternion:
    """A quaternion in MuJoCo's order ``(w, x, y, z)`` as ``(x, y, z, w)``, ``w >= 0``."""
    w, x, y, z = (float(v) for v in quat_wxyz)
    if w < 0:
        x, y, z, w = -x, -y, -z, -w
    return (x, y, z, w)
