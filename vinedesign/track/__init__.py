"""Camera tracking of the tip on the table: the marker layout, the camera model, a renderer of
synthetic (SYNTHETIC) camera frames that owns the truth, the tracker and the frame sources.

``markers`` and ``camera`` are pure numpy (no OpenCV at import); ``render``, ``tracker`` and
``sources`` import OpenCV (``cv2``) inside their functions, so that loading the package costs
nothing to a command that does not track. Equations and measured figures: docs/tracking.md.
"""

from vinedesign.track.camera import CameraModel, default_camera, load_camera, save_camera
from vinedesign.track.markers import MarkerLayout, TableMarker, default_layout, load_layout, marker_corners_mm, save_layout

__all__ = ["CameraModel", "MarkerLayout", "TableMarker", "default_camera", "default_layout", "load_camera",
           "load_layout", "marker_corners_mm", "save_camera", "save_layout"]
