"""Old name of ``egodist.camera.extrinsics`` (before issue 24's camera package): the same module."""

import sys

import egodist.camera.extrinsics as _module

sys.modules[__name__] = _module
