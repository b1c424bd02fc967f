"""The one error type for bad input: it names the field at fault."""


class ConfigError(ValueError):
    """Invalid configuration or input. ``field`` names the key, e.g. ``controls.v_max``."""

    def __init__(self, field: str, problem: str) -> None:
        super().__init__(f"{field}: {problem}")
        self.field = field
        self.problem = problem
