"""The execution package's error type."""


class ExecutionError(ValueError):
    """Bad input to a trajectory, a controller or a simulation, naming the field and the value."""
