"""Import Open3D with the libusb it links against, even on machines that lack the system one."""

from __future__ import annotations

import ctypes
from types import ModuleType


def preload_libusb() -> None:
    """Load the ``libusb-1.0.so.0`` shipped by ``libusb-package`` into the global namespace.

    Open3D's Linux wheel links against ``libusb-1.0.so.0``; a bare Debian image has none, and
    ``import open3d`` then fails. Loading the bundled copy first with ``RTLD_GLOBAL`` satisfies
    the dynamic linker by soname. Harmless where the system library exists.
    """
    try:
        import libusb_package

        path = libusb_package.get_library_path()
        if path is not None:
            ctypes.CDLL(str(path), mode=ctypes.RTLD_GLOBAL)
    except (ImportError, OSError):
        pass


def import_open3d() -> ModuleType:
    """Return the ``open3d`` module, preloading libusb first."""
    preload_libusb()
    import open3d

    return open3d
