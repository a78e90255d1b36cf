"""Configuration: component base model, the registry-built ``RunConfig``, YAML loading."""

from sphkit.config.base import Component, Section
from sphkit.config.loading import ConfigError, load_config, validate_config
from sphkit.config.model import run_config_model

__all__ = ["Component", "Section", "ConfigError", "load_config", "validate_config", "run_config_model"]
