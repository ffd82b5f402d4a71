"""The file contracts as JSON Schemas (draft 2020-12): locate, load, validate.

The schemas live in the repository's ``schemas/json/`` (one per input kind;
a wheel ships them as package data, see :mod:`vtvl.resources`); they describe
exactly the files of ``jobs/paper/``. ``validate`` refuses a
document with a :class:`SchemaValidationError` (a ``ValueError``) naming the
offending key path, in the same dotted form the core loaders use
(``engines.mounts[1].position_body_m``).

JSON Schema's ``number`` admits NaN and infinities (every range check is
false for NaN, so NaN passes them), and Python's ``json`` module reads
``NaN``/``Infinity`` tokens. Here numbers must be finite, and
:func:`load_document` refuses those tokens.

This module needs only ``jsonschema`` and :mod:`vtvl.resources`; it calls
nothing of the compiled core.
"""
from __future__ import annotations

import json
import math
import os
import re
from functools import lru_cache
from pathlib import Path
from typing import Any, Iterable, Sequence, Union

import jsonschema
from jsonschema import Draft202012Validator
from jsonschema.exceptions import ValidationError, best_match

from vtvl import resources

#: kind -> schema file name in schemas/json/
KINDS = {
    "vehicle": "vehicle.schema.json",
    "controller": "controller.schema.json",
    "scenario": "scenario.schema.json",
    "paper-results": "paper-results.schema.json",
}

#: kind -> the value the document's ``schema`` key must hold
SCHEMA_IDS = {kind: f"vtvl.{kind}/1" for kind in KINDS}

SCHEMA_DIR = resources.json_schema_dir()

KeyPath = tuple  # of str (object keys) and int (array indices)


class SchemaNotFoundError(FileNotFoundError):
    """A schema file is missing from the package data."""


class SchemaValidationError(ValueError):
    """A document breaks its schema.

    ``path`` is the key path of the first (most relevant) error as a tuple,
    ``dotted_path`` / ``json_path`` the same as text, ``errors`` every error
    as ``(dotted_path, message)``.
    """

    def __init__(self, kind: str, path: KeyPath, message: str, errors: Sequence[tuple[str, str]]):
        self.kind = kind
        self.path = tuple(path)
        self.dotted_path = dotted_path(path)
        self.json_path = json_path(path)
        self.errors = list(errors)
        text = f"{kind}: {self.dotted_path or '<document>'}: {message}"
        others = [p for p, _ in self.errors[1:]]
        if others:
            shown = ", ".join(p or "<document>" for p in others[:10])
            more = f", ... ({len(others) - 10} more)" if len(others) > 10 else ""
            text += f" (also: {shown}{more})"
        super().__init__(text)


def _is_finite_number(checker: Any, instance: Any) -> bool:
    if not Draft202012Validator.TYPE_CHECKER.is_type(instance, "number"):
        return False
    return isinstance(instance, int) or math.isfinite(instance)


#: Draft 2020-12 with finite numbers only (NaN and +-inf fail ``"type": "number"``).
StrictValidator = jsonschema.validators.extend(
    Draft202012Validator,
    type_checker=Draft202012Validator.TYPE_CHECKER.redefine("number", _is_finite_number),
)


def _check_kind(kind: str) -> str:
    if kind not in KINDS:
        raise ValueError(f"unknown schema kind {kind!r}; expected one of {sorted(KINDS)}")
    return kind


def schema_path(kind: str) -> Path:
    """Path of the schema file of ``kind`` ('vehicle', 'controller', 'scenario', 'paper-results')."""
    path = SCHEMA_DIR / KINDS[_check_kind(kind)]
    if not path.is_file():
        raise SchemaNotFoundError(
            f"schema file for {kind!r} not found at {path}: the package data is incomplete "
            f"(vtvl.resources reads it from {resources.origin()} {resources.data_root()}); "
            f"reinstall vtvl"
        )
    return path


@lru_cache(maxsize=None)
def _load_schema_cached(kind: str) -> str:
    return schema_path(kind).read_text(encoding="utf-8")


def load_schema(kind: str) -> dict:
    """The schema of ``kind`` as a dict (a fresh copy each call)."""
    return json.loads(_load_schema_cached(_check_kind(kind)))


def validator(kind: str) -> Any:
    """A strict draft 2020-12 validator (finite numbers, format checking) for ``kind``."""
    return StrictValidator(load_schema(kind), format_checker=Draft202012Validator.FORMAT_CHECKER)


def key_path(error: ValidationError) -> KeyPath:
    """The key path an error is about.

    For ``additionalProperties`` and ``required`` the error sits on the
    enclosing object; this adds the unexpected or missing key (the first in
    sorted order when there are several), and for ``propertyNames`` the bad
    name, so the path names the offending key itself.
    """
    path = tuple(error.absolute_path)
    instance, schema = error.instance, error.schema
    if error.validator == "additionalProperties" and isinstance(instance, dict) and isinstance(schema, dict):
        known = set(schema.get("properties", {}))
        patterns = [re.compile(p) for p in schema.get("patternProperties", {})]
        extras = sorted(k for k in instance if k not in known and not any(p.search(k) for p in patterns))
        if extras:
            return path + (extras[0],)
    elif error.validator == "required" and isinstance(instance, dict):
        missing = sorted(k for k in error.validator_value if k not in instance)
        if missing:
            return path + (missing[0],)
    elif "propertyNames" in error.absolute_schema_path and isinstance(instance, str):
        # a bad key: the error's instance is the key itself, its path the enclosing object
        return path + (instance,)
    return path


def dotted_path(path: Iterable[Union[str, int]]) -> str:
    """('engines', 'mounts', 1, 'position_body_m') -> 'engines.mounts[1].position_body_m'."""
    out = ""
    for part in path:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += f".{part}" if out else str(part)
    return out


def json_path(path: Iterable[Union[str, int]]) -> str:
    """('engines', 'mounts', 1) -> '$.engines.mounts[1]' (the form of ValidationError.json_path)."""
    text = dotted_path(path)
    if not text:
        return "$"
    return "$" + text if text.startswith("[") else "$." + text


def primary_error(errors: Iterable[ValidationError]) -> ValidationError | None:
    """The error to report first: an unknown key (it usually explains a missing
    one nearby), else jsonschema's best match."""
    errors = list(errors)
    unknown = [e for e in errors if e.validator == "additionalProperties"]
    if unknown:
        return min(unknown, key=lambda e: dotted_path(key_path(e)))
    return best_match(errors)


def _message(error: ValidationError) -> str:
    if error.validator == "type" and isinstance(error.instance, float) and not math.isfinite(error.instance):
        return f"non-finite number {error.instance!r} is not allowed"
    if error.validator == "additionalProperties":
        return f"unknown key {key_path(error)[-1]!r}"
    if error.validator == "required":
        return f"missing required key {key_path(error)[-1]!r}"
    if error.validator == "const":
        return f"{error.instance!r} is not {error.validator_value!r}"
    return error.message


def _is_ancestor(error: ValidationError, of: ValidationError) -> bool:
    node = of.parent
    while node is not None:
        if node is error:
            return True
        node = node.parent
    return False


def iter_errors(document: Any, kind: str) -> list[ValidationError]:
    """Every schema error of ``document``, sorted by key path."""
    return sorted(validator(kind).iter_errors(document), key=lambda e: dotted_path(key_path(e)))


def _refuse_constant(token: str) -> Any:
    raise ValueError(f"non-finite number {token} is not valid JSON")


def _no_duplicates(pairs: list[tuple[str, Any]]) -> dict:
    out: dict = {}
    for key, value in pairs:
        if key in out:
            raise ValueError(f"duplicate key {key!r}")
        out[key] = value
    return out


def loads_document(text: str) -> Any:
    """Strict JSON: no NaN/Infinity tokens, no duplicate keys."""
    return json.loads(text, parse_constant=_refuse_constant, object_pairs_hook=_no_duplicates)


def load_document(path: Union[str, os.PathLike]) -> Any:
    """Read a JSON file strictly (see :func:`loads_document`); errors name the file."""
    try:
        return loads_document(Path(path).read_text(encoding="utf-8"))
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from exc


def validate(document: Any, kind: str) -> None:
    """Check ``document`` (a parsed dict, or a path to a JSON file) against the
    schema of ``kind``; raise :class:`SchemaValidationError` naming the key path."""
    if isinstance(document, (str, os.PathLike)):
        document = load_document(document)
    errors = iter_errors(document, kind)
    if not errors:
        return
    first = primary_error(errors)
    # a oneOf error whose context holds the primary one adds nothing
    rest = [e for e in errors if e is not first and not _is_ancestor(e, first)]
    listed = [(dotted_path(key_path(e)), _message(e)) for e in [first, *rest]]
    raise SchemaValidationError(kind, key_path(first), _message(first), listed)


__all__ = [
    "KINDS",
    "SCHEMA_DIR",
    "SCHEMA_IDS",
    "SchemaNotFoundError",
    "SchemaValidationError",
    "StrictValidator",
    "dotted_path",
    "iter_errors",
    "json_path",
    "key_path",
    "load_document",
    "load_schema",
    "loads_document",
    "primary_error",
    "schema_path",
    "validate",
    "validator",
]
