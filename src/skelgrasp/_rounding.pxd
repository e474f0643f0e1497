# Rounding to the nearest whole number, ties to even, as rint and rintf give it in the
# default rounding mode (and NumPy's rint): an add and a subtract of 2^52 (2^23 for a float)
# on the magnitude, which every x86-64 has and the compiler vectorises, where rint is a
# call to the C library without SSE4.1. Magnitudes from 2^52 (2^23) on, the infinite and
# NaN are whole already, and stay.

from libc.math cimport copysign, copysignf, fabs, fabsf


cdef inline double nearest(double x) noexcept nogil:
    cdef double magnitude = fabs(x)
    cdef double rounded = copysign((magnitude + 4503599627370496.0) - 4503599627370496.0, x)
    # (A select, not a branch: the loops around it vectorise.)
    return rounded if magnitude < 4503599627370496.0 else x


cdef inline float nearestf(float x) noexcept nogil:
    cdef float magnitude = fabsf(x)
    cdef float rounded = copysignf((magnitude + <float>8388608.0) - <float>8388608.0, x)
    return rounded if magnitude < <float>8388608.0 else x
