"""Old name of ``egodist.camera.exif`` (before issue 24's camera package): the same module."""

import sys

import egodist.camera.exif as _module

sys.modules[__name__] = _module
