"""Old name of ``egodist.camera.frames`` (before issue 24's camera package): the same module."""

import sys

import egodist.camera.frames as _module

sys.modules[__name__] = _module
