"""The planner package's error type."""


class PlannerError(ValueError):
    """An invalid planning problem or option; the message names the field and what is wrong, and ``field`` is the
    field's name (``time_limit``, ``planner``, ...) for callers that report it apart from the message."""

    def __init__(self, message: str, field: str | None = None):
        super().__init__(message)
        self.field = field
