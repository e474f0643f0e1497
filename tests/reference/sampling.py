""":mod:`skelgrasp.view.sampling`'s kernels in NumPy."""

import numpy as np


def samples(depth: np.ndarray, stride: int) -> tuple[np.ndarray, np.ndarray]:
    z = depth[::stride, ::stride].astype(np.float32)
    with np.errstate(invalid="ignore"):
        ok = np.isfinite(z) & (z > 0)
    return np.where(ok, z, np.float32(np.nan)), ok


def camera_points(z: np.ndarray, ok: np.ndarray, ray_x: np.ndarray, ray_y: np.ndarray
                  ) -> np.ndarray:
    x = np.broadcast_to(ray_x[None], z.shape)[ok] * z[ok]
    y = np.broadcast_to(ray_y[:, None], z.shape)[ok] * z[ok]
    return np.stack([x, y, z[ok]], axis=1).astype(np.float64)


def support_coordinates(z: np.ndarray, ray_x: np.ndarray, ray_y: np.ndarray,
                        rotation: np.ndarray, shift: np.ndarray
                        ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return tuple(z * (rotation[0, k] * ray_x[None] + rotation[1, k] * ray_y[:, None]
                      + rotation[2, k]) - shift[k] for k in range(3))


def sparse_spacing(z: np.ndarray, ray_x: np.ndarray, ray_y: np.ndarray, flags: np.ndarray,
                   normal: np.ndarray, stride: np.float32, focal_px: np.float32,
                   percentile: float) -> np.float32:
    rows, cols = np.nonzero(flags)
    x, y = ray_x[cols], ray_y[rows]
    facing = np.abs(normal[0] * x + normal[1] * y + normal[2])
    step = stride * z[rows, cols] * (x * x + y * y + 1) / (focal_px * np.maximum(facing, 0.05))
    return np.percentile(step, percentile)
