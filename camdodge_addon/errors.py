"""The one exception type CamDodge raises for bad input or an impossible request.

Operators turn it into ``self.report({'ERROR'}, ...)``; the CLI into exit code 2 with one
line on stderr; scripts see a ``ValueError`` subclass with a message meant for people.
"""


class CamDodgeError(ValueError):
    """Bad input or a request CamDodge cannot carry out; the scene was left unchanged."""
