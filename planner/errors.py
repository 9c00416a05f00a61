"""The planner package's error type."""


class PlannerError(ValueError):
    """An invalid planning problem or option; the message names the field and what is wrong."""
