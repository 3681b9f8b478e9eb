"""Old name of camera profiles (before issue 24's camera package): ``egodist.distance.profiles``, a
camera with its fitted Equation (1); the file schema is ``egodist.camera.profiles``."""

import sys

import egodist.distance.profiles as _module

sys.modules[__name__] = _module
