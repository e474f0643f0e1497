"""The support fit's loops: the hypotheses' planes, their scores and the refinement's
inliers (:mod:`skelgrasp.view.support`)."""

import numpy as np

from libc.math cimport fabs, fabsf, sqrt
from libc.stdint cimport int64_t


def hypotheses(const double[:, :] sample, const int64_t[:, :] triples):
    """The plane through each triple of the ``(n, 3)`` sample points: unit normals toward
    the camera (the origin on their positive side), offsets, and whether the triple spans
    a plane at all (the others' normals are NaN or meaningless, never scored)."""
    cdef Py_ssize_t k = triples.shape[0], i, ia, ib, ic
    normals_array = np.empty((k, 3))
    offsets_array = np.empty(k)
    good_array = np.empty(k, dtype=np.bool_)
    cdef double[:, ::1] normals = normals_array
    cdef double[::1] offsets = offsets_array
    cdef unsigned char[::1] good = good_array.view(np.uint8)
    cdef double u0, u1, u2, v0, v1, v2, n0, n1, n2, norm, offset
    with nogil:
        for i in range(k):
            ia, ib, ic = triples[i, 0], triples[i, 1], triples[i, 2]
            u0 = sample[ib, 0] - sample[ia, 0]
            u1 = sample[ib, 1] - sample[ia, 1]
            u2 = sample[ib, 2] - sample[ia, 2]
            v0 = sample[ic, 0] - sample[ia, 0]
            v1 = sample[ic, 1] - sample[ia, 1]
            v2 = sample[ic, 2] - sample[ia, 2]
            n0, n1, n2 = u1 * v2 - u2 * v1, u2 * v0 - u0 * v2, u0 * v1 - u1 * v0
            norm = sqrt(n0 * n0 + n1 * n1 + n2 * n2)
            good[i] = norm > 1e-9
            n0, n1, n2 = n0 / norm, n1 / norm, n2 / norm
            offset = -(n0 * sample[ia, 0] + n1 * sample[ia, 1] + n2 * sample[ia, 2])
            if offset < 0:
                n0, n1, n2, offset = -n0, -n1, -n2, -offset
            normals[i, 0], normals[i, 1], normals[i, 2], offsets[i] = n0, n1, n2, offset
    return normals_array, offsets_array, good_array


def counts(const float[:, ::1] planes, const float[:, :] normals, const float[::1] offsets,
           float tolerance, float behind):
    """Per plane (``normals`` and ``offsets``, float32), how many of the points
    (``planes``: ``(3, n)``, a row per coordinate) lie within ``tolerance`` of it, and how
    many lie behind that band by up to ``behind``, the heights in float32 in NumPy's order
    (the counts are the same in any order of the points)."""
    cdef Py_ssize_t n = planes.shape[1], planes_count = normals.shape[0], k, i
    inliers_array = np.zeros(planes_count, dtype=np.int64)
    behind_array = np.zeros(planes_count, dtype=np.int64)
    cdef int64_t[::1] inliers = inliers_array, far_counts = behind_array
    cdef const float* x = &planes[0, 0]
    cdef const float* y = &planes[1, 0]
    cdef const float* z = &planes[2, 0]
    cdef float a, b, c, d, h, deepest = -tolerance - behind
    cdef int64_t near, far
    with nogil:
        for k in range(planes_count):
            a, b, c, d = normals[k, 0], normals[k, 1], normals[k, 2], offsets[k]
            near = 0
            far = 0
            for i in range(n):
                h = x[i] * a + y[i] * b + z[i] * c + d
                near += fabsf(h) <= tolerance
                far += (deepest <= h) & (h < -tolerance)
            inliers[k] = near
            far_counts[k] = far
    return inliers_array, behind_array


def within(const double[:, :] points, const double[::1] products, double offset,
           double tolerance):
    """The ``(n, 3)`` points within ``tolerance`` of the plane, given their ``products``
    with its normal and its offset (NumPy's boolean indexing of rows costs a few times
    more than the plane's products)."""
    cdef Py_ssize_t n = products.shape[0], i, k = 0, count = 0
    keep_array = np.empty(n, dtype=np.uint8)
    cdef unsigned char[::1] keep = keep_array
    with nogil:
        for i in range(n):
            keep[i] = fabs(products[i] + offset) <= tolerance
            count += keep[i]
    out_array = np.empty((count, 3))
    cdef double[:, ::1] out = out_array
    with nogil:
        for i in range(n):
            if keep[i]:
                out[k, 0], out[k, 1], out[k, 2] = points[i, 0], points[i, 1], points[i, 2]
                k += 1
    return out_array


def centred(const double[:, :] points, const double[::1] centre):
    """``points - centre`` for ``(n, 3)`` points, one point at a time (NumPy broadcasts a
    row of three slowly)."""
    cdef Py_ssize_t n = points.shape[0], i, k
    out_array = np.empty((n, 3))
    cdef double[:, ::1] out = out_array
    with nogil:
        for i in range(n):
            for k in range(3):
                out[i, k] = points[i, k] - centre[k]
    return out_array
