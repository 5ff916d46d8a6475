"""Capture: the frames the pipeline fuses, simulated from a mesh or read from recorded files.

- :mod:`.frame`: :class:`Frame` and :class:`FrameSet`, what every source gives.
- :mod:`.simulated`: the ray-casting sensor (Open3D) and :mod:`.noise`, its depth noise.
- :mod:`.depth_files`: depth and colour image files.
- :mod:`.transforms`, :mod:`.redwood`: one module per recorded format; :mod:`.formats` reads any.
"""

from .frame import Frame, FrameSet

__all__ = ["Frame", "FrameSet"]
