# The k-th smallest of a buffer of floats, shared by the kernels that take medians
# (_medians.pyx) and percentiles (view/_sampling.pyx).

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
