# NumPy's maximum and minimum of two doubles, NaN-propagating, shared by the jaws' kernels
# (fit/_fingers.pyx, fit/_contacts.pyx).

from libc.math cimport isnan


cdef inline double most(double a, double b) noexcept nogil:
    """NumPy's maximum: the first where it is not below the second, or NaN."""
    return a if a >= b or isnan(a) else b


cdef inline double least(double a, double b) noexcept nogil:
    """NumPy's minimum: the first where it is not above the second, or NaN."""
    return a if a <= b or isnan(a) else b
