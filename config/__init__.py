"""Configuration machinery (the lowest layer): schema fields, validation, YAML, the shared sections."""

from gws.config.schema import (
    ConfigError,
    SourceOf,
    build_dataclass,
    build_typed,
    builder_of,
    check_fields,
    read_yaml,
    spec,
    spec_of,
)
from gws.config.sections import PhysicsConfig, SafetyConfig, WorkspaceConfig

__all__ = ["ConfigError", "PhysicsConfig", "SafetyConfig", "SourceOf", "WorkspaceConfig", "build_dataclass",
           "build_typed", "builder_of", "check_fields", "read_yaml", "spec",
           "spec_of"]
