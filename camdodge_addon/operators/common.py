"""What every CamDodge operator shares: error reporting and result messages."""

from ..errors import CamDodgeError


def run_reported(operator, function, *args, **kwargs):
    """Call ``function``; report a CamDodgeError as an ERROR and cancel.

    Returns ``({'FINISHED'}, result)`` or ``({'CANCELLED'}, None)``. Any other exception
    is a bug and propagates (Blender shows it with its traceback).
    """
    try:
        result = function(*args, **kwargs)
    except CamDodgeError as exc:
        operator.report({"ERROR"}, str(exc))
        return {"CANCELLED"}, None
    for warning in getattr(result, "warnings", ()) or ():
        operator.report({"WARNING"}, warning)
    return {"FINISHED"}, result
