"""The project's one error type for bad user input."""


class ConfigError(ValueError):
    """Raised for an invalid configuration value; the message names the offending key."""

    def __init__(self, key: str, message: str) -> None:
        self.key = key
        super().__init__(f"{key}: {message}")
