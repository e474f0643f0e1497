# The k-th smallest of a buffer of floats and its median, shared by the kernels that take
# medians (_medians.pyx, view/_walls.pyx) and percentiles (view/_sampling.pyx).

ctypedef fused real:
    float
    double


cdef inline real select(real* values, Py_ssize_t n, Py_ssize_t k) noexcept nogil:
    """The ``k``-th smallest of the ``n`` values, moved to ``values[k]``, the smaller ones
    before it and the larger after (Wirth's selection: a median costs a few passes)."""
    cdef Py_ssize_t low = 0, high = n - 1, i, j
    cdef real pivot, swap
    while low < high:
        pivot = values[k]
        i, j = low, high
        while True:
            while values[i] < pivot:
                i += 1
            while pivot < values[j]:
                j -= 1
            if i <= j:
                swap = values[i]
                values[i] = values[j]
                values[j] = swap
                i += 1
                j -= 1
            if i > j:
                break
        if j < k:
            low = i
        if k < i:
            high = j
    return values[k]


cdef inline real median(real* values, Py_ssize_t n) noexcept nogil:
    """The median of the ``n`` values (reordered; ``n > 0``), as NumPy's: the middle one,
    or the mean of the two middle ones in the values' precision."""
    cdef real middle = select(values, n, n // 2), lower
    cdef Py_ssize_t i
    if n % 2 == 0:
        # The selection left the lower half before the middle: its largest is the other.
        lower = values[0]
        for i in range(1, n // 2):
            if values[i] > lower:
                lower = values[i]
        middle = (lower + middle) / <real>2
    return middle
