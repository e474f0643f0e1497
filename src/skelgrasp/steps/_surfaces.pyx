"""The surfaces' growth back over their cut cells (:mod:`skelgrasp.steps.surfaces`)."""

import numpy as np

from libc.math cimport INFINITY, fabsf, sqrtf


cdef inline bint _labelled_beside(const int[:, ::1] labels, Py_ssize_t r, Py_ssize_t c
                                  ) noexcept nogil:
    """Whether an 8-neighbour of cell (r, c) holds a piece."""
    cdef Py_ssize_t rows = labels.shape[0], cols = labels.shape[1], rr, cc
    for rr in range(max(r - 1, 0), min(r + 2, rows)):
        for cc in range(max(c - 1, 0), min(c + 2, cols)):
            if (rr != r or cc != c) and labels[rr, cc] > 0:
                return True
    return False


def grown_back(const int[:, ::1] pieces, const float[:, ::1] seen_h,
               const unsigned char[:, ::1] inside, Py_ssize_t rounds, float step):
    """``pieces`` grown over the cut cells (``inside`` and in no piece), a cell a round for
    at most ``rounds`` rounds: each free cell joins the piece of the 8-neighbour whose height
    (``seen_h``, float32, inf where unknown) is nearest its own, the first in row order
    among equals, if that is within ``step``. A round reads the pieces as they were before
    it; the growth ends early where no cell joins.

    A free cell's choice changes only when a neighbour joins a piece: after the first
    round, which asks every free cell beside a piece, a round asks only the free cells
    beside those that joined in the one before (the same cells as rounds over the whole
    grid, at the cost of the front)."""
    cdef Py_ssize_t rows = pieces.shape[0], cols = pieces.shape[1]
    cdef Py_ssize_t r, c, dy, dx, rr, cc, k, i, n_asked = 0, n_joined
    out_array = np.array(pieces, dtype=np.int32)
    cdef int[:, ::1] out = out_array
    cdef Py_ssize_t[::1] asked = np.empty(max(rows * cols, 1), dtype=np.intp)
    cdef Py_ssize_t[::1] joined = np.empty(max(rows * cols, 1), dtype=np.intp)
    cdef int[::1] joined_label = np.empty(max(rows * cols, 1), dtype=np.int32)
    cdef int[:, ::1] marked = np.full((rows, cols), -1, dtype=np.int32)
    cdef float nearest, apart, here
    cdef int best, label
    with nogil:
        if rounds > 0:
            for r in range(rows):
                for c in range(cols):
                    if inside[r, c] and out[r, c] == 0 and _labelled_beside(out, r, c):
                        asked[n_asked] = r * cols + c
                        n_asked += 1
        for k in range(rounds):
            n_joined = 0
            for i in range(n_asked):
                r = asked[i] // cols
                c = asked[i] - r * cols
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
                        label = out[rr, cc]
                        if label <= 0:
                            continue
                        apart = fabsf(seen_h[rr, cc] - here)
                        # NaN (both unknown) is never nearer.
                        if apart < nearest:
                            nearest = apart
                            best = label
                if nearest <= step:
                    joined[n_joined] = asked[i]
                    joined_label[n_joined] = best
                    n_joined += 1
            if n_joined == 0:
                break
            for i in range(n_joined):
                r = joined[i] // cols
                out[r, joined[i] - r * cols] = joined_label[i]
            # The next round asks the free cells beside this round's, each once.
            n_asked = 0
            for i in range(n_joined):
                r = joined[i] // cols
                c = joined[i] - r * cols
                for rr in range(max(r - 1, 0), min(r + 2, rows)):
                    for cc in range(max(c - 1, 0), min(c + 2, cols)):
                        if inside[rr, cc] and out[rr, cc] == 0 and marked[rr, cc] != k:
                            marked[rr, cc] = k
                            asked[n_asked] = rr * cols + cc
                            n_asked += 1
    return out_array


def folds(const float[:, ::1] gx, const float[:, ::1] gy, const unsigned char[:, ::1] known,
          const unsigned char[:, ::1] inside, Py_ssize_t half, float cos_fold):
    """The cells ``inside`` where the surface's unit normals ``(-gx, -gy, 1) / norm`` at two
    ``known`` cells ``half`` cells before and after (along a row, a column or a diagonal)
    have a cosine below ``cos_fold`` (``h x w`` bool). The norm and the cosine add their
    terms in order, in float32, as NumPy's norm and einsum do."""
    cdef Py_ssize_t rows = gx.shape[0], cols = gx.shape[1], r, c, k, dy, dx
    normal_array = np.empty((rows, cols, 3), dtype=np.float32)
    out_array = np.zeros((rows, cols), dtype=np.bool_)
    cdef float[:, :, ::1] normal = normal_array
    cdef unsigned char[:, ::1] out = out_array.view(np.uint8)
    cdef float x, y, norm, cosine
    cdef Py_ssize_t[4] steps_y, steps_x
    steps_y[:] = [0, half, half, half]
    steps_x[:] = [half, 0, half, -half]
    with nogil:
        # (Only a known cell's normal is read: a region fills a fraction of its box.)
        for r in range(rows):
            for c in range(cols):
                if not known[r, c]:
                    continue
                x = -gx[r, c]
                y = -gy[r, c]
                norm = sqrtf((x * x + y * y) + <float>1)
                normal[r, c, 0] = x / norm
                normal[r, c, 1] = y / norm
                normal[r, c, 2] = <float>1 / norm
        for r in range(rows):
            for c in range(cols):
                if not inside[r, c]:
                    continue
                for k in range(4):
                    dy = steps_y[k]
                    dx = steps_x[k]
                    if (r - dy < 0 or r + dy >= rows or c - dx < 0 or c + dx >= cols
                            or c + dx < 0 or c - dx >= cols):
                        continue
                    if not (known[r - dy, c - dx] and known[r + dy, c + dx]):
                        continue
                    cosine = (normal[r - dy, c - dx, 0] * normal[r + dy, c + dx, 0]
                              + normal[r - dy, c - dx, 1] * normal[r + dy, c + dx, 1])
                    cosine = cosine + normal[r - dy, c - dx, 2] * normal[r + dy, c + dx, 2]
                    if cosine < cos_fold:
                        out[r, c] = 1
                        break
    return out_array
