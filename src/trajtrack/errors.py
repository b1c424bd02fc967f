"""The one error type for bad input: it names the field at fault, on one short line."""

MOST_FIELD = 160     # characters of a field name shown in a message
MOST_PROBLEM = 300   # characters of a problem shown in a message


def _printable(text: str) -> str:
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)


def one_line(text: object, most: int) -> str:
    """``text`` on one line (control characters escaped, e.g. a newline as ``\\n``) and at
    most ``most`` characters, its middle elided as `` ... ``."""
    text = str(text)
    if len(text) <= most and len(shown := _printable(text)) <= most:
        return shown
    half = (most - 5) // 2
    return f"{_printable(text[:half])[:half]} ... {_printable(text[-half:])[-half:]}"


class ConfigError(ValueError):
    """Invalid configuration or input. ``field`` names the key with its full table path,
    e.g. ``controls.v_max`` or ``controller.cec.weights.Q``; the message is one line."""

    def __init__(self, field: str, problem: str) -> None:
        self.field = one_line(field, MOST_FIELD)
        self.problem = one_line(problem, MOST_PROBLEM)
        super().__init__(f"{self.field}: {self.problem}")

    def __reduce__(self) -> tuple:
        return ConfigError, (self.field, self.problem)
