"""One exception type for every user-facing fault.

The CLI turns a :class:`WarpcatchError` into one line on stderr and a non-zero exit.
Messages name the file (where there is one) and the fault, e.g.
``robot.urdf: joint 'j2' names parent link 'l9', which does not exist``.
"""


class WarpcatchError(Exception):
    """A fault in user input (file, flag, checkpoint) or a detected simulation fault."""


def fail(path, message) -> "WarpcatchError":
    """Build an error naming ``path`` (a file) and ``message`` (the fault)."""
    return WarpcatchError(f"{path}: {message}" if path else str(message))
