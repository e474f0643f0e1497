"""The jaw fit's passes over its candidates: the pre-shape, the fingers' depths, the
verdicts, and whether anything near reaches the palm (:mod:`skelgrasp.fit.fingers`)."""

import numpy as np

from libc.math cimport ceil, floor, isfinite
from libc.stdint cimport int64_t

from skelgrasp._extrema cimport least, most

ctypedef fused real:
    float
    double

ctypedef fused top_real:
    float
    double


def preshape(const double[:, :] centres, const double[:, ::1] axes,
             const double[:, ::1] part, const double[::1] sizes):
    """Candidate ``i``'s pre-shape, at ``centres[i]`` (x, y) with its closing axis
    ``axes[:, i]`` (cos, sin) and the object's part ``part[:, i]`` (from, to) along it;
    ``sizes``: pixels per metre, the most opening, the room the pre-shape leaves, the
    widest free object, the margin and the pad (pixels).

    Returns ``(8, n)`` float64: the jaws' centre x and y (the part's middle), the
    object's width and the opening (the room wider, at most the most), and along the axis
    (pixels) the object's rim with the margin, the pads' inner face, the farther of those
    two and the pads' outer face; and ``(n,)`` bool: whether the object is wider than the
    widest free."""
    cdef Py_ssize_t n = centres.shape[0], i
    out_array = np.empty((8, n))
    too_wide_array = np.empty(n, dtype=np.bool_)
    cdef double[:, ::1] out = out_array
    cdef unsigned char[::1] too_wide = too_wide_array.view(np.uint8)
    cdef double px_per_m = sizes[0], max_opening_m = sizes[1], preshape_m = sizes[2]
    cdef double free_m = sizes[3], margin_px = sizes[4], pad_px = sizes[5]
    cdef double middle, half, width, opening, rim, inner
    with nogil:
        for i in range(n):
            middle = 0.5 * (part[0, i] + part[1, i])
            half = 0.5 * (part[1, i] - part[0, i])
            out[0, i] = centres[i, 0] + middle * axes[0, i]
            out[1, i] = centres[i, 1] + middle * axes[1, i]
            width = 2 * half / px_per_m
            opening = least(max_opening_m, width + preshape_m)
            rim = half + margin_px
            inner = 0.5 * opening * px_per_m
            out[2, i] = width
            out[3, i] = opening
            out[4, i] = rim
            out[5, i] = inner
            out[6, i] = most(inner, rim)
            out[7, i] = inner + pad_px
            too_wide[i] = not width <= free_m
    return out_array, too_wide_array


def depths(const real[:, ::1] under, const top_real[::1] top_m, const double[::1] low,
           const double[::1] top, double rise_both):
    """The fingers' depths from the highest thing ``under`` the pads, on their path and
    under the palm (rows) and the object's ``top_m``: each operation in the precision
    NumPy gives it, the obstacles' (``low``: their floor, clearance and finger length in
    it), the top's (``top``: its clearance, aim, least grip and a tiny tolerance in it)
    and the wider of the two where they meet (``rise_both``: the contacts' rise in it).

    Returns ``(4, n)`` float64 holding values of the wider precision: the tips' height,
    their depth below the top, its share of the depth they aim for and the rise over
    which the contacts' slopes are measured; ``(n,)`` bool: whether the depth is short of
    the least grip; and ``(2, n)`` in the obstacles' precision: how high the fingers' and
    the palm's obstacles hold the tips."""
    cdef Py_ssize_t n = top_m.shape[0], i
    # The wider precision: a single operation in double rounded to float is float's own
    # (double has more than twice float's digits), so each is done in double and rounded.
    cdef bint single = real is float and top_real is float
    levels_array = np.empty((4, n))
    short_array = np.empty(n, dtype=np.bool_)
    held_array = np.empty((2, n), dtype=np.float32 if real is float else np.float64)
    cdef double[:, ::1] levels = levels_array
    cdef unsigned char[::1] short = short_array.view(np.uint8)
    cdef real[:, ::1] held = held_array
    cdef real floor_low = <real>low[0], clearance_low = <real>low[1]
    cdef real length_low = <real>low[2], fingers, below_fingers, below_palm
    cdef top_real clearance_top = <top_real>top[0], aim_top = <top_real>top[1]
    cdef top_real grip_top = <top_real>top[2], tiny_top = <top_real>top[3], needed
    cdef double tip, down, share
    with nogil:
        for i in range(n):
            # What is lower than an object is the support, kept clear of by the margin.
            fingers = <real>most(under[0, i], under[1, i])
            if not fingers >= floor_low:
                fingers = 0
            below_fingers = fingers + clearance_low
            below_palm = under[2, i] + clearance_low - length_low
            held[0, i] = below_fingers
            held[1, i] = below_palm
            tip = most(most(clearance_low, most(below_fingers, below_palm)),
                        <top_real>(top_m[i] - aim_top))
            down = top_m[i] - tip
            if single:
                down = <float>down
            needed = <top_real>most(least(grip_top, <top_real>(top_m[i] - clearance_top)),
                                     0.0)
            short[i] = not down >= <top_real>(needed - tiny_top)
            # Of the aim, not of what the object's height allows: a low object's whole
            # height is still a shallow grip, and the score compares objects.
            share = down / most(aim_top, tiny_top)
            if single:
                share = <float>share
            levels[0, i] = tip
            levels[1, i] = down
            levels[2, i] = least(most(share, 0.0), 1.0)
            levels[3, i] = least(rise_both, 0.5 * down)
    return levels_array, short_array, held_array


def verdicts(const double[:, ::1] contacts, const unsigned char[::1] short,
             const real[:, ::1] held, const unsigned char[::1] too_wide, double cone_rad,
             const int64_t[::1] codes):
    """The fit's verdicts (``codes``: valid, contact oblique, contact slope, finger
    collision, palm collision, object too wide; a later one over an earlier one) from the
    contacts' angles and tilts (rows) against the friction cone, the depth ``short`` of a
    grip and what ``held`` the tips up (the fingers' and the palm's obstacles), and the
    object's width; and the contact angle the score weighs (the tilt where the angle is
    inside the cone)."""
    cdef Py_ssize_t n = short.shape[0], i
    verdict_array = np.empty(n, dtype=np.int64)
    contact_array = np.empty(n)
    cdef int64_t[::1] verdict = verdict_array
    cdef double[::1] contact = contact_array
    cdef bint inside
    cdef int64_t code
    with nogil:
        for i in range(n):
            inside = contacts[0, i] <= cone_rad
            code = codes[0]
            if not inside:
                code = codes[1]
            if not contacts[1, i] <= cone_rad:
                code = codes[2]
            if short[i] and held[0, i] >= held[1, i]:
                code = codes[3]
            if short[i] and held[0, i] < held[1, i]:
                code = codes[4]
            if too_wide[i]:
                code = codes[5]
            verdict[i] = code
            contact[i] = contacts[1, i] if inside else contacts[0, i]
    return verdict_array, contact_array


def palm_free(const real[:, :] heights, const double[:, :] centres, double reach_px,
              real below):
    """Whether every cell within ``reach_px`` of every finite centre (their box grown by
    it, as a slice of the heights takes it) is lower than ``below`` or unknown: one pass
    over the centres and one over their box, which stops at the first cell as high."""
    cdef double least_x = np.inf, least_y = np.inf, most_x = -np.inf, most_y = -np.inf
    cdef double x, y
    cdef Py_ssize_t height = heights.shape[0], width = heights.shape[1], i, r, c
    cdef Py_ssize_t first_row, end_row, first_col, end_col
    cdef bint free = True
    with nogil:
        for i in range(centres.shape[0]):
            x = centres[i, 0]
            y = centres[i, 1]
            if isfinite(x) and isfinite(y):
                least_x = min(least_x, x)
                most_x = max(most_x, x)
                least_y = min(least_y, y)
                most_y = max(most_y, y)
        if least_x <= most_x:
            first_row = max(<Py_ssize_t>floor(least_y - reach_px - 1), 0)
            end_row = min(<Py_ssize_t>ceil(most_y + reach_px + 2), height)
            first_col = max(<Py_ssize_t>floor(least_x - reach_px - 1), 0)
            end_col = min(<Py_ssize_t>ceil(most_x + reach_px + 2), width)
            # (A negative end counts from the far edge, as a slice's.)
            if end_row < 0:
                end_row = max(end_row + height, 0)
            if end_col < 0:
                end_col = max(end_col + width, 0)
            for r in range(first_row, end_row):
                for c in range(first_col, end_col):
                    if heights[r, c] >= below:
                        free = False
                        break
                if not free:
                    break
    return free
