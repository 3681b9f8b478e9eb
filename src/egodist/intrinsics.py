"""Old name of ``egodist.camera.files`` (before issue 24's camera package): the same module."""

import sys

import egodist.camera.files as _module

sys.modules[__name__] = _module
