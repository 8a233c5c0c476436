"""Specifications: schemas and settings, safe YAML, model files and where files are found.

Pure data, validated whole at load; nothing here builds a model or runs anything.
"""

from .._lazy import lazy_exports

__getattr__, __dir__ = lazy_exports(__name__, {
    **dict.fromkeys(("find_resource", "list_resources", "load_yaml", "model_search_path", "parse_yaml",
                     "scenario_search_path"), ".files"),
    **dict.fromkeys(("MODEL_SCHEMA_HEADER", "ModelSpec", "load_model_spec", "model_schema"), ".model_spec"),
    **dict.fromkeys(("REQUIRED", "Field", "Settings", "check_value", "freeze", "setting", "thaw", "validate"),
                    ".schema"),
})

__all__ = [
    "Field",
    "REQUIRED",
    "Settings",
    "setting",
    "validate",
    "check_value",
    "freeze",
    "thaw",
    "ModelSpec",
    "MODEL_SCHEMA_HEADER",
    "load_model_spec",
    "model_schema",
    "load_yaml",
    "parse_yaml",
    "model_search_path",
    "scenario_search_path",
    "find_resource",
    "list_resources",
]
