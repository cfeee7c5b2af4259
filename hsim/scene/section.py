"""The base of every scene section: strict validation of plain data, errors as SceneError.

Every section (:mod:`hsim.scene.schema`, :mod:`hsim.scene.collisions`) derives from
:class:`_Section`: unknown keys and loose types are errors, values are final (frozen), and a
failed validation raises :class:`~hsim.errors.SceneError` worded by :mod:`hsim.scene.errors`.
Inputs are made plain first (:func:`_plain`): numpy arrays and scalars, tuples and paths become
lists, numbers and strings, and mapping keys must be text.
"""
from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import BaseModel, ConfigDict, ValidationError

from hsim.errors import SceneError

from .errors import join_path, scene_error


class _Section(BaseModel):
    """Base of every scene section: unknown keys and loose types are errors, values are final.

    Constructing a section raises :class:`SceneError` (not pydantic's ``ValidationError``),
    and numpy arrays, numpy scalars, tuples and paths are accepted as plain lists, numbers
    and strings.
    """

    # Instances passed in are revalidated (copied): resolving defaults must not touch them.
    model_config = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False, frozen=True,
                              populate_by_name=True, revalidate_instances="always")

    def __init__(self, /, **data: Any):
        plain = _plain(data)
        try:
            super().__init__(**plain)
        except ValidationError as err:
            raise scene_error(err, plain, type(self)) from None

    # Marks this __init__ as pydantic's own (as RootModel does), so that nested sections are
    # validated in one pass and errors keep their full key path.
    __init__.__pydantic_base_init__ = True  # type: ignore[attr-defined]

    @classmethod
    def model_validate(cls, obj: Any, **kwargs: Any):
        """Validate a mapping (e.g. parsed YAML); raises :class:`SceneError`."""
        plain = _plain(obj)
        try:
            return super().model_validate(plain, **kwargs)
        except ValidationError as err:
            raise scene_error(err, plain, cls) from None


def _resolve(section: BaseModel, **values: Any) -> None:
    """Fill defaults that depend on other sections into a just-validated (frozen) section."""
    for name, value in values.items():
        object.__setattr__(section, name, value)
    section.__pydantic_fields_set__.update(values)


def _plain(data: Any, where: str = "") -> Any:
    """Numpy arrays and scalars, tuples and paths as plain lists, numbers and strings.

    Mapping keys must be non-empty text: YAML reads unquoted ``yes``/``no``/``on``/``off`` as
    booleans and ``1`` as a number, which would otherwise surface as a puzzling path.
    """
    if isinstance(data, np.ndarray):
        return data.tolist()
    if isinstance(data, np.generic):
        return data.item()
    if isinstance(data, Path):
        return str(data)
    if isinstance(data, Mapping):
        for key in data:
            if not isinstance(key, str) or not key:
                raise SceneError(join_path(where, repr(key)), data[key],
                                 "text keys (quote a key that YAML reads as a boolean, a number "
                                 "or nothing, e.g. 'on': or '1':)")
        return {key: _plain(value, join_path(where, key)) for key, value in data.items()}
    if isinstance(data, (list, tuple)):
        # Only mappings (particle groups) get their index: rows of numbers can be millions.
        return [_plain(value, f"{where}[{i}]" if isinstance(value, Mapping) else where)
                for i, value in enumerate(data)]
    return data
