"""The surfaces' growth back over their cut cells (:mod:`skelgrasp.steps.surfaces`)."""

import numpy as np

from libc.math cimport INFINITY, fabsf


def grown_back(const int[:, ::1] pieces, const float[:, ::1] seen_h,
               const unsigned char[:, ::1] inside, Py_ssize_t rounds, float step):
    """``pieces`` grown over the cut cells (``inside`` and in no piece), a cell a round for
    at most ``rounds`` rounds: each free cell joins the piece of the 8-neighbour whose height
    (``seen_h``, float32, inf where unknown) is nearest its own, the first in row order
    among equals, if that is within ``step``. A round reads the pieces as they were before
    it; the growth ends early where no cell is free or none joins."""
    cdef Py_ssize_t rows = pieces.shape[0], cols = pieces.shape[1]
    cdef Py_ssize_t r, c, dy, dx, rr, cc, k
    out_array = np.array(pieces, dtype=np.int32)
    before_array = np.empty_like(out_array)
    cdef int[:, ::1] out = out_array, before = before_array
    cdef float nearest, apart, here
    cdef int best, label
    cdef bint free, taken
    with nogil:
        for k in range(rounds):
            before[...] = out
            free = taken = False
            for r in range(rows):
                for c in range(cols):
                    if not inside[r, c] or before[r, c] != 0:
                        continue
                    free = True
                    nearest = INFINITY
                    best = 0
                    here = seen_h[r, c]
                    for dy in range(-1, 2):
                        rr = r + dy
                        if rr < 0 or rr >= rows:
                            continue
                        for dx in range(-1, 2):
                            cc = c + dx
                            if (dy == 0 and dx == 0) or cc < 0 or cc >= cols:
                                continue
                            label = before[rr, cc]
                            if label <= 0:
                                continue
                            apart = fabsf(seen_h[rr, cc] - here)
                            # NaN (both unknown) is never nearer.
                            if apart < nearest:
                                nearest = apart
                                best = label
                    if nearest <= step:
                        out[r, c] = best
                        taken = True
            if not free or not taken:
                break
    return out_array
