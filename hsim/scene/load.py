"""Reading a scene: YAML files or mappings, ``key.path=value`` overrides, then validation.

:func:`load_scene` reads YAML (with YAML 1.2's floats: ``1e3`` is a number), applies the
overrides of the command line (``hsim run scene.yaml key=value``, ``--set``) to the raw mapping
and validates the result as a :class:`~hsim.scene.Scene`.
"""
from __future__ import annotations

import re
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import yaml

from hsim.errors import SceneError

from .schema import Scene


class _Loader(yaml.SafeLoader):
    """A safe YAML loader that also reads ``1e3`` and ``2E-5`` as floats, as YAML 1.2 does."""


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?[0-9][0-9_]*(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"),
    list("-+0123456789"))

_KEY_PATH = re.compile(r"^[A-Za-z_]\w*(?:\.[A-Za-z_]\w*)*$")


def load_scene(source: str | Path | Mapping[str, Any], overrides: Iterable[str] = ()) -> Scene:
    """Read and validate a scene.

    Args:
        source: path of a YAML file, or a mapping with the same content.
        overrides: ``"key.path=value"`` strings applied to the raw data before validation,
            e.g. ``"collisions.e=0.1"``, ``"run.until=5"``, ``"box.size=[10, 10]"``; the value
            is YAML and missing sections are created.

    Raises:
        SceneError: naming the first problem's key path, the value and what was expected.

    Example:
        >>> scene = load_scene({"dimension": 1, "run": {"until": 1.0},
        ...     "particles": {"position": [[0.0], [2.0]], "velocity": [[1.0], [-1.0]]}},
        ...     overrides=["collisions={model: restitution, e: 0.5}"])
        >>> scene.collisions.e, scene.box.kind
        (0.5, 'open')
    """
    return Scene.model_validate(apply_overrides(_read(source), overrides))


def _read(source: str | Path | Mapping[str, Any]) -> Mapping[str, Any]:
    """The raw scene mapping from a mapping or a YAML file."""
    if isinstance(source, Mapping):
        return source
    if not isinstance(source, (str, Path)):
        raise SceneError("scene", source, "a mapping of sections (dimension, particles, run, "
                                          "...) or the path of a YAML file")
    return read_yaml_mapping(source, "scene",
                             "a mapping of sections (dimension, particles, run, ...)")


def read_yaml_mapping(path: str | Path, field: str, expected: str,
                      error: type[SceneError] = SceneError) -> Mapping[str, Any]:
    """The mapping that the YAML file ``path`` holds (read with hsim's float rules).

    An unreadable file, invalid YAML or a document that is not a mapping raises
    ``error(field, value, expected)`` naming the file; ``expected`` says what the mapping is.
    """
    path = Path(path)
    try:
        data = yaml.load(path.read_text(), Loader=_Loader)
    except OSError as err:
        raise error(field, str(path), f"a readable YAML file ({err.strerror})") from None
    except yaml.YAMLError as err:
        raise error(field, str(path), f"valid YAML ({err})") from None
    if not isinstance(data, Mapping):
        raise error(field, data, f"{expected} in {path}")
    return data


def apply_overrides(data: Mapping[str, Any], overrides: Iterable[str]) -> dict[str, Any]:
    """A copy of ``data`` with ``"key.path=value"`` overrides applied (see :func:`load_scene`).

    Only the mappings along each override path are copied, so ``data`` is left as it was.
    """
    if isinstance(overrides, str):
        overrides = [overrides]
    result = dict(data)
    for index, text in enumerate(overrides):
        keys, value = _parse_override(index, text)
        node = result
        for depth, key in enumerate(keys[:-1]):
            child = node.get(key)
            if child is None:
                child = {}
            elif not isinstance(child, Mapping):
                raise SceneError(".".join(keys[:depth + 1]), child,
                                 f"a mapping, to set {'.'.join(keys)} inside it")
            node[key] = dict(child)
            node = node[key]
        node[keys[-1]] = value
    return result


def _parse_override(index: int, text: str) -> tuple[list[str], Any]:
    """Split ``"a.b=value"`` into ``(["a", "b"], parsed value)``."""
    key, sep, value_text = text.partition("=") if isinstance(text, str) else ("", "", "")
    key = key.strip()
    if not sep or not _KEY_PATH.match(key):
        raise SceneError(f"overrides[{index}]", text, "key.path=value, e.g. collisions.e=0.1")
    try:
        value = yaml.load(value_text, Loader=_Loader)
    except yaml.YAMLError:
        raise SceneError(f"overrides[{index}]", text,
                         "a YAML value after '=', e.g. box.size=[10, 10]") from None
    return key.split("."), value
