"""The root of the ``scenarios`` exception hierarchy."""


class ScenarioError(ValueError):
    """Root of every error raised by ``scenarios``: the message names the file, the key and
    what was expected."""
