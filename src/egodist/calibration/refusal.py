"""The one exception calibration steps raise when the data cannot support their result."""


class Refused(ValueError):
    """Data that cannot give a trustworthy result; ``reason`` is printed instead of numbers."""

    def __init__(self, reason: str):
        super().__init__(reason)
        self.reason = reason
