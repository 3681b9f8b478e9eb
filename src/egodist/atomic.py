"""Old name of ``egodist.safe_output`` (the output-safety policy, before issue 24): the same module."""

import sys

import egodist.safe_output as _module

sys.modules[__name__] = _module
