""":mod:`skelgrasp.view.ring`'s kernel in SciPy."""

import numpy as np
from scipy import ndimage


def box_cells(labels: np.ndarray, count: int) -> int:
    return sum((rows.stop - rows.start) * (cols.stop - cols.start)
               for rows, cols in ndimage.find_objects(labels, max_label=count - 1))
