"""Step 4's passes: the samples' code, each rectangle's samples summarised, and the
verdicts (:mod:`skelgrasp.steps.selection`)."""

import numpy as np

from libc.math cimport NAN, isfinite, rintf
from libc.stdint cimport int64_t

ctypedef fused real:
    float
    double


def sample_code(const unsigned char[:, :] mask, const unsigned char[:, :] zone,
                const real[:, :] depth):
    """``uint8`` image: 1 on the mask, 2 in the zone, 4 with depth (finite and above 0)."""
    cdef Py_ssize_t rows = mask.shape[0], cols = mask.shape[1], r, c
    out_array = np.empty((rows, cols), dtype=np.uint8)
    cdef unsigned char[:, ::1] out = out_array
    cdef real z
    with nogil:
        for r in range(rows):
            for c in range(cols):
                z = depth[r, c]
                out[r, c] = ((mask[r, c] != 0) | ((zone[r, c] != 0) << 1)
                             | ((isfinite(z) and z > 0) << 2))
    return out_array


cdef inline void _sort(real* values, Py_ssize_t n) noexcept nogil:
    """Insertion sort of ``n`` finite values (a rectangle's centre line: a few dozen)."""
    cdef Py_ssize_t i, j
    cdef real value
    for i in range(1, n):
        value = values[i]
        j = i - 1
        while j >= 0 and values[j] > value:
            values[j + 1] = values[j]
            j -= 1
        values[j + 1] = value


def summary(const float[:, ::1] rects, const float[::1] t_len, const float[::1] t_wid,
            const unsigned char[:, :] code, const real[:, :] depth, real th,
            double min_valid):
    """What step 4 needs of each rectangle's samples: rectangle ``i`` centred on
    ``rects[0:2, i]`` (x, y), its axis ``rects[2:4, i]`` (cos, sin), length and breadth
    ``rects[4:6, i]``, sampled at the shares ``t_len`` of its length and ``t_wid`` (odd
    counts) of its breadth, each sample rounded to its pixel of ``code`` and ``depth``.

    Returns ``(5, n)`` int64: the last position before the centre off the zone (-1 for
    none), the first after it (the count of positions for none), the first and last
    position of the object's mask in the part between (-1 for none) and how many have it;
    ``(3, n)`` bool: whether the centre sample is on the mask, a finger part is blocked
    (a sample with depth not deeper than ``th`` below the reference), one has depth at
    fewer than ``min_valid`` of its samples; ``(n,)`` bool: whether the rectangle leaves
    the image; and the reference depth, the median of the mask's samples with depth on
    the part's centre line (NaN for none)."""
    cdef Py_ssize_t n = rects.shape[1], n_len = t_len.shape[0], n_wid = t_wid.shape[0]
    cdef Py_ssize_t height = depth.shape[0], width = depth.shape[1]
    cdef Py_ssize_t mid = n_len // 2, line = n_wid // 2, i, j, k, m, left, right, x, y
    dtype = np.float32 if real is float else np.float64
    ints_array = np.empty((5, n), dtype=np.int64)
    flags_array = np.empty((3, n), dtype=np.bool_)
    outside_array = np.empty(n, dtype=np.bool_)
    reference_array = np.empty(n, dtype=dtype)
    cdef int64_t[:, ::1] ints = ints_array
    cdef unsigned char[:, ::1] out_flags = flags_array.view(np.uint8)
    cdef unsigned char[::1] outside = outside_array.view(np.uint8)
    cdef real[::1] reference = reference_array
    cdef unsigned char[:, ::1] flags = np.empty((n_len, n_wid), dtype=np.uint8)
    cdef real[:, ::1] z = np.empty((n_len, n_wid), dtype=dtype)
    cdef real[::1] top = np.empty(max(n_len, 1), dtype=dtype)
    cdef float[::1] across_s = np.empty(n_wid, np.float32)
    cdef float[::1] across_c = np.empty(n_wid, np.float32)
    cdef unsigned char[::1] zone_any = np.empty(n_len, np.uint8)
    cdef unsigned char[::1] mask_any = np.empty(n_len, np.uint8)
    cdef int64_t[::1] seen = np.empty(n_len, np.int64)
    cdef float along, across, x_along, y_along
    cdef unsigned char flag, bits
    cdef int64_t seen_k, seen_left, seen_right, first, last, count
    cdef bint out, hit
    cdef real ref
    with nogil:
        for i in range(n):
            for j in range(n_wid):
                across = t_wid[j] * rects[5, i]
                across_s[j] = across * rects[3, i]
                across_c[j] = across * rects[2, i]
            out = False
            for k in range(n_len):
                along = t_len[k] * rects[4, i]
                x_along = rects[0, i] + along * rects[2, i]
                y_along = rects[1, i] + along * rects[3, i]
                # A position's flags together, and its depth read whether or not it has
                # depth (read below only where it has): no branch per sample.
                bits = 0
                seen_k = 0
                for j in range(n_wid):
                    x = <Py_ssize_t>rintf(x_along - across_s[j])
                    y = <Py_ssize_t>rintf(y_along + across_c[j])
                    if x < 0 or x >= width or y < 0 or y >= height:
                        out = True
                        flags[k, j] = 0
                        continue
                    flag = code[y, x]
                    flags[k, j] = flag
                    z[k, j] = depth[y, x]
                    seen_k += (flag >> 2) & 1
                    bits |= flag
                zone_any[k] = (bits & 2) != 0
                mask_any[k] = (bits & 1) != 0
                seen[k] = seen_k
            outside[i] = out
            left = -1
            for k in range(mid):
                if not zone_any[k]:
                    left = k
            right = n_len
            for k in range(n_len - 1, mid, -1):
                if not zone_any[k]:
                    right = k
            ints[0, i] = left
            ints[1, i] = right
            out_flags[0, i] = (flags[mid, line] & 1) != 0
            m = 0
            for k in range(left + 1, right):
                if (flags[k, line] & 5) == 5:
                    top[m] = z[k, line]
                    m += 1
            if m == 0:
                ref = NAN
            else:
                _sort(&top[0], m)
                # (A sum in the depth's precision, halved in it, as NumPy's.)
                ref = (top[(m - 1) // 2] + top[m // 2]) * <real>0.5
            reference[i] = ref
            hit = False
            for k in range(n_len):
                if left < k < right:
                    continue
                for j in range(n_wid):
                    if flags[k, j] & 4 and not (z[k, j] - ref > th):
                        hit = True
                        break
                if hit:
                    break
            out_flags[1, i] = hit
            seen_left = 0
            seen_right = 0
            for k in range(left + 1):
                seen_left += seen[k]
            for k in range(right, n_len):
                seen_right += seen[k]
            out_flags[2, i] = not (seen_left >= min_valid * n_wid * max(left + 1, 1)
                                   and seen_right >= min_valid * n_wid * max(n_len - right, 1))
            first = -1
            last = -1
            count = 0
            for k in range(left + 1, right):
                if mask_any[k]:
                    if first < 0:
                        first = k
                    last = k
                    count += 1
            ints[2, i] = first
            ints[3, i] = last
            ints[4, i] = count
    return ints_array, flags_array, outside_array, reference_array


def verdicts(const int64_t[:, ::1] ints, const unsigned char[:, ::1] flags,
             const unsigned char[::1] outside, const real[::1] reference,
             const double[::1] step, Py_ssize_t n_len, const int64_t[::1] failures):
    """The verdicts from :func:`summary`'s arrays of ``n_len`` positions ``step`` apart:
    each of the five ``failures`` where its condition holds (finger depth missing, finger
    collision, object too wide, centre off the object, out of the image; a later one over
    an earlier one), else 0; and the object's width (its mask's positions, each a step)
    and extent along the axis from the centre, each end half a step beyond its position
    (0 and NaN where the centre is off the object)."""
    cdef Py_ssize_t n = ints.shape[1], mid = n_len // 2, i
    verdict_array = np.zeros(n, dtype=np.int64)
    width_array, from_array, to_array = np.empty(n), np.empty(n), np.empty(n)
    cdef int64_t[::1] verdict = verdict_array
    cdef double[::1] width = width_array, part_from = from_array, part_to = to_array
    cdef bint centre_on
    cdef double half_step
    with nogil:
        for i in range(n):
            centre_on = flags[0, i] and isfinite(reference[i])
            if flags[2, i]:
                verdict[i] = failures[0]
            if flags[1, i]:
                verdict[i] = failures[1]
            if ints[0, i] < 0 or ints[1, i] >= n_len:
                verdict[i] = failures[2]
            if not centre_on:
                verdict[i] = failures[3]
            if outside[i]:
                verdict[i] = failures[4]
            if centre_on:
                half_step = 0.5 * step[i]
                width[i] = ints[4, i] * step[i]
                part_from[i] = (ints[2, i] - mid) * step[i] - half_step
                part_to[i] = (ints[3, i] - mid) * step[i] + half_step
            else:
                width[i] = 0.0
                part_from[i] = NAN
                part_to[i] = NAN
    return verdict_array, width_array, from_array, to_array
