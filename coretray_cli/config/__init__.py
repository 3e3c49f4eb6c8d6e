"""Config models (pydantic) and their YAML loader."""

from coretray_cli.config.base import StrictModel, load_config, parse_config, read_yaml

__all__ = ["StrictModel", "load_config", "parse_config", "read_yaml"]
