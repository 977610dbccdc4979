"""The project's one error type for bad user input."""


class ConfigError(ValueError):
    """Raised for an invalid configuration value; the message names the offending key.

    A component names its own argument (``gravity``); the config builder re-raises the error under the
    config key (``system.gravity``).
    """

    def __init__(self, key: str, message: str) -> None:
        self.key = key
        self.message = message
        super().__init__(f"{key}: {message}")
