"""Old name of ``egodist.camera.profiles`` (before issue 24's camera package): the same module."""

import sys

import egodist.camera.profiles as _module

sys.modules[__name__] = _module
