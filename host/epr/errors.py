"""Errors epr raises on purpose.

Every error a user can cause is an `EprError`; the command line prints its message and exits
with status 2, the API lets it propagate. Input errors derive from `ValueError` so callers can
catch them the ordinary way.
"""


class EprError(Exception):
    """Base of every error epr raises on purpose (message is meant for a person)."""


class InputError(EprError, ValueError):
    """Bad input: a scene or mesh file, a command-line value, an API argument.

    `source` names the file or option at fault; the message always starts with it.
    """

    def __init__(self, source, problem):
        self.source = str(source)
        self.problem = problem
        super().__init__(f"{self.source}: {problem}")


class DeviceError(EprError, RuntimeError):
    """The OpenCL device failed: no device, a kernel build error, out of resources, lost device."""


class InputNotice(UserWarning):
    """Something a scene's files ask for that epr does not model (a material, a texture): the
    render goes on without it, and says so once. `source` names the file."""

    def __init__(self, source, problem):
        self.source = str(source)
        self.problem = problem
        super().__init__(f"{self.source}: {problem}")
