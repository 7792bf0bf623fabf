"""YAML read as ROS reads its params files: ``1.0e9`` and ``1e-3`` are numbers.

PyYAML's ``safe_load`` follows YAML 1.1, whose float pattern needs a dot and a signed
exponent (``1.0e+9``); ``1.0e9`` or ``1e-3`` come back as strings, and a scenario's
``feedrate: 1.0e9`` would be refused as "not a number". ROS's own params parser, and YAML 1.2,
read them as floats. :func:`safe_load` adds YAML 1.2's float pattern to the safe loader, so the
project's files mean what ROS would read in them.
"""

from __future__ import annotations

import re
from typing import Any

import yaml

__all__ = ["Loader", "safe_load"]

# YAML 1.2 core schema floats (plus 1.1's forms that the safe loader already has).
_FLOAT = re.compile(r"""^(?:
    [-+]?(?:\.[0-9]+|[0-9]+(?:\.[0-9]*)?)(?:[eE][-+]?[0-9]+)?
  | [-+]?\.(?:inf|Inf|INF)
  | \.(?:nan|NaN|NAN)
)$""", re.VERBOSE)


class Loader(yaml.SafeLoader):  # type: ignore[misc]
    """The safe loader with YAML 1.2 floats (integers stay integers)."""


# Resolvers are tried in order: integers first (``7`` stays int), then the 1.2 float pattern.
Loader.yaml_implicit_resolvers = {
    key: list(resolvers) for key, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()}
Loader.add_implicit_resolver("tag:yaml.org,2002:float", _FLOAT, list("-+0123456789."))


def safe_load(text: str) -> Any:
    """Parse one YAML document safely, with YAML 1.2 floats."""
    return yaml.load(text, Loader=Loader)  # a SafeLoader: no arbitrary objects
