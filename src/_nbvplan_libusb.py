"""Make a plain ``import open3d`` work where the system has no libusb (loaded from a .pth file).

A meta-path hook waits for the first import of ``open3d`` and only then loads the libusb that
``libusb-package`` ships, so interpreter start-up pays nothing but this module's import.
"""

import sys


class _PreloadLibusbForOpen3d:
    @staticmethod
    def find_spec(name, path=None, target=None):
        if name == "open3d":
            try:
                sys.meta_path.remove(_PreloadLibusbForOpen3d)
            except ValueError:
                pass
            try:
                import ctypes

                import libusb_package

                lib = libusb_package.get_library_path()
                if lib is not None:
                    ctypes.CDLL(str(lib), mode=ctypes.RTLD_GLOBAL)
            except Exception:  # never break an unrelated import
                pass
        return None


if _PreloadLibusbForOpen3d not in sys.meta_path:
    sys.meta_path.insert(0, _PreloadLibusbForOpen3d)
