"""The execution package's error type."""


class ExecutionError(ValueError):
    """Bad input to a trajectory, a controller or a simulation, naming the field and the value; ``field`` is the
    input's name (``gains``, ``rate``, ...) for callers that report it apart from the message."""

    def __init__(self, message: str, field: str | None = None):
        super().__init__(message)
        self.field = field
