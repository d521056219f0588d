"""Exceptions of the core: user-input errors name the offending key or field."""


class ConfigError(ValueError):
    """A preset, scenario, fault spec or CLI value is missing, malformed or out of range.

    The message always names the offending key/field (for example
    ``"preset 'realistic': mass: must be > 0, got -1.0"`` or
    ``"fault[2].efficiency: ..."``), so a user can fix the input without reading code.
    """
