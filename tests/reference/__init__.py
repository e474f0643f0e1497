"""The compiled kernels' meaning in NumPy: what each ``_*.pyx`` kernel computes, written
plainly, which ``test_kernels.py`` compares with the kernels bit for bit."""
