"""The virtual top-down view: a camera frame re-seen from straight above its support.

The paper's steps assume a camera looking straight down at a table. A real cell's camera is
tilted, sees bin walls and robot parts, and loses depth beside every edge. This package
turns a frame into what a camera far above the support, looking along its normal, would
see (frames in :mod:`skelgrasp.types`): the heights above the support on a grid of fixed
metric resolution, as Dex-Net and VGN do, so that

* "highest object" means highest above the support, whatever is nearest the lens;
* the support is flat in the view, so a region cannot leak down a tilted table;
* the cost depends on the workspace's size in metres, not on the camera's pixels;
* what is not an object in the workspace (walls, rims, an arm from the image border) is
  known before the walk starts, and still blocks fingers.

What counts as an object (:attr:`TopDownView.objects`): cells higher than the frame's
object height (:func:`object_height`) above the support, inside the workspace, not part
of a surface that runs to the edge of the camera's view, and not under something raised
that is not an object (an arm reaching over an object, seen from a tilted camera, lies
above some of its cells).
The workspace is the user's, else the support's own area (the convex hull of its largest
piece, shrunk by a margin), and, where a ring of raised cells encloses more floor than a
gripper's opening squared (a tote standing on the table), only the floor inside the ring,
a wall's thickness and the margin in from its outer face.

Cells no camera pixel saw are of three kinds. Gaps of a cell or two between samples are
filled with their highest seen neighbour. Occlusion shadows (the camera cannot see behind an
object) may hide anything up to the line of sight: each shadow cell is filled with the top
of the space the camera cannot see there, a ramp from the occluder's top down to the
support, so a finger goes there only where nothing hidden could reach it. Dropouts (the
camera sees down to the support, but no depth came back, as beside every edge of a
structured-light sensor) are filled with the lowest height on their rim, the support beside
an object. Holes outside the support's area stay unknown (NaN).

The builder (:func:`view_builder`, :mod:`.builder`) composes the modules that each do one of
these jobs.
"""

from skelgrasp.types import TopDownView
from skelgrasp.view.builder import NoView, UnfilledView, ViewParams, view_builder, with_objects
from skelgrasp.view.support_frame import object_height, support_spread

__all__ = [
    "NoView",
    "TopDownView",
    "UnfilledView",
    "ViewParams",
    "object_height",
    "support_spread",
    "view_builder",
    "with_objects",
]
