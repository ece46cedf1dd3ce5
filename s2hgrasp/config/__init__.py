"""Typed configuration: dataclasses hold every option and default; YAML and CLI give overrides."""

from s2hgrasp.config.core import (
    ConfigError,
    apply_overrides,
    check_one_of,
    config_to_dict,
    from_dict,
    load_config,
    save_config,
)

__all__ = [
    "ConfigError",
    "apply_overrides",
    "check_one_of",
    "config_to_dict",
    "from_dict",
    "load_config",
    "save_config",
]
