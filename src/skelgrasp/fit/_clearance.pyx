"""The highest height under oriented boxes of the view (:mod:`skelgrasp.fit.clearance`)."""

import numpy as np

from libc.math cimport INFINITY, rint

ctypedef fused real:
    float
    double


def box_max(const real[:, :] heights, const unsigned char[:, :] hidden,
            const double[:, :] axes, const double[:, :] span, const double[::1] t,
            const double[::1] across, bint mirrored):
    """The highest of ``heights`` under each candidate's box: candidate ``i`` at
    ``axes[0:2, i]`` (x, y), its axis ``axes[2:4, i]`` (cos, sin), its box from
    ``span[0, i]`` to ``span[1, i]`` along it at the shares ``t`` and at ``across``
    across it (and its mirror image through the centre where ``mirrored``), each sample
    rounded to its cell; off the view, unknown (NaN) and ``hidden`` cells (``hidden``
    empty: none) count as nothing there, and a box with nothing there is -inf.

    A sample counts where it is higher than the highest so far: one comparison that NaN
    fails, not a test for NaN first (whose branch, on a view with gaps, costs more than
    the rest of the sample). The maximum is the same in any order."""
    cdef Py_ssize_t n = axes.shape[1], n_across = across.shape[0], n_t = t.shape[0]
    cdef Py_ssize_t height = heights.shape[0], width = heights.shape[1], i, j, k, mirror
    cdef Py_ssize_t row, col
    cdef bint masked = hidden.shape[0] > 0
    out_array = np.empty(n, dtype=np.float32 if real is float else np.float64)
    cdef real[::1] out = out_array
    cdef double[::1] shift_x = np.empty(n_across), shift_y = np.empty(n_across)
    cdef double best, sign, a, x_along, y_along, x, y
    cdef real value
    with nogil:
        for i in range(n):
            for j in range(n_across):
                shift_x[j] = across[j] * axes[3, i]
                shift_y[j] = across[j] * axes[2, i]
            best = -INFINITY
            for mirror in range(2 if mirrored else 1):
                sign = -1.0 if mirror else 1.0
                for k in range(n_t):
                    a = sign * (span[0, i] + t[k] * (span[1, i] - span[0, i]))
                    x_along = axes[0, i] + a * axes[2, i]
                    y_along = axes[1, i] + a * axes[3, i]
                    # (Two loops: without shadows, the comparison is a select, not a
                    # branch.)
                    if masked:
                        for j in range(n_across):
                            x = rint(x_along - shift_x[j])
                            y = rint(y_along + shift_y[j])
                            if 0 <= x < width and 0 <= y < height:
                                row = <Py_ssize_t>y
                                col = <Py_ssize_t>x
                                value = heights[row, col]
                                if value > best and not hidden[row, col]:
                                    best = value
                    else:
                        for j in range(n_across):
                            x = rint(x_along - shift_x[j])
                            y = rint(y_along + shift_y[j])
                            if 0 <= x < width and 0 <= y < height:
                                value = heights[<Py_ssize_t>y, <Py_ssize_t>x]
                                if value > best:
                                    best = value
            out[i] = <real>best
    return out_array
