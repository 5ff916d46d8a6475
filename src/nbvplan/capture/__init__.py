"""Capture: the frames the pipeline fuses, simulated from a mesh or read from recorded files.

- :mod:`.frame`: :class:`Frame` and :class:`FrameSet`, what every source gives.
- :mod:`.simulated`: the ray-casting sensor (Open3D) and :mod:`.noise`, its depth noise.
- :mod:`.depth_files`, :mod:`.poses`, :mod:`.intrinsics`: depth and colour images, pose files and
  camera calibrations as recorders write them; :mod:`.depth_frames` turns them into frames.
- :mod:`.transforms` (nerfstudio), :mod:`.tum` (TUM RGB-D), :mod:`.folder` (Open3D/Redwood and
  plain folders): one module per recorded format; :mod:`.formats` reads any.
"""

from .frame import Frame, FrameSet

__all__ = ["Frame", "FrameSet"]
