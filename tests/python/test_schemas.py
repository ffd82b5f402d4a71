"""The JSON Schemas of schemas/json/ against the shipped files of jobs/paper/.

Every shipped file validates; every schema is a valid draft 2020-12 schema that
describes each property and closes each object; every malformed variant of
malformed_variants.py is refused with an error that names the mutated key.
"""
from __future__ import annotations

import json
import re

import pytest
from jsonschema import Draft202012Validator

import malformed_variants as mv

from vtvl import resources, schemas

KINDS = mv.KINDS
IDENT = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


def plain_validator(kind: str) -> Draft202012Validator:
    schema = schemas.load_schema(kind)
    return Draft202012Validator(schema, format_checker=Draft202012Validator.FORMAT_CHECKER)


def is_prefix(short: tuple, long: tuple) -> bool:
    return long[: len(short)] == short


# ---------------------------------------------------------------------------
# the schemas themselves


@pytest.mark.parametrize("kind", KINDS)
def test_schema_is_valid_draft_2020_12(kind):
    schema = schemas.load_schema(kind)
    assert schema["$schema"] == "https://json-schema.org/draft/2020-12/schema"
    Draft202012Validator.check_schema(schema)
    schemas.StrictValidator.check_schema(schema)


@pytest.mark.parametrize("kind", KINDS)
def test_schema_id_is_the_files_schema_key(kind):
    schema = schemas.load_schema(kind)
    expected = f"vtvl.{kind}/1"
    assert schema["$id"] == expected == schemas.SCHEMA_IDS[kind]
    assert schema["properties"]["schema"]["const"] == expected
    assert "schema" in schema["required"]
    assert mv.shipped(kind)["schema"] == expected
    assert schemas.schema_path(kind).name == f"{kind}.schema.json"


def _walk(node, where=()):
    """Yield (location, subschema) for every subschema."""
    if isinstance(node, dict):
        yield where, node
        for key, value in node.items():
            if key in ("properties", "patternProperties", "$defs"):
                for name, sub in value.items():
                    yield from _walk(sub, where + (key, name))
            elif key in ("items", "additionalProperties", "propertyNames", "not"):
                yield from _walk(value, where + (key,))
            elif key in ("prefixItems", "oneOf", "anyOf", "allOf"):
                for i, sub in enumerate(value):
                    yield from _walk(sub, where + (key, i))


@pytest.mark.parametrize("kind", KINDS)
def test_every_property_has_a_description(kind):
    missing = []
    for where, node in _walk(schemas.load_schema(kind)):
        for name, sub in node.get("properties", {}).items():
            text = sub.get("description", "")
            if not (isinstance(text, str) and len(text) >= 3):
                missing.append("/".join(map(str, where + ("properties", name))))
    assert not missing, f"properties without a description: {missing}"


@pytest.mark.parametrize("kind", KINDS)
def test_every_object_is_closed_except_free_form_places(kind):
    free = []
    for where, node in _walk(schemas.load_schema(kind)):
        is_object = node.get("type") == "object" or "properties" in node
        if not is_object:
            continue
        extra = node.get("additionalProperties", True)
        if extra is False:
            continue
        if isinstance(extra, dict) and "propertyNames" in node:
            continue  # a map: label -> closed object
        free.append(where)
    names = {w[-1] for w in free}
    assert names <= {"provenance"}, f"open objects: {free}"


@pytest.mark.parametrize("kind", KINDS)
def test_numbers_carry_ranges_where_physical(kind):
    # a spot check of the rules, independent of the variants below
    schema = schemas.load_schema(kind)
    text = json.dumps(schema)
    assert '"exclusiveMinimum": 0' in text or kind == "paper-results"
    for where, node in _walk(schema):
        for name, sub in node.get("properties", {}).items():
            if name.endswith(("_kg", "_hz", "_s")) and sub.get("type") == "number":
                assert "minimum" in sub or "exclusiveMinimum" in sub, (where, name)
            if name == "damping_ratio" or name == "natural_freq_hz":
                assert sub.get("exclusiveMinimum") == 0, (where, name)
            if "fraction" in name and sub.get("type") == "number":
                assert (sub.get("minimum"), sub.get("maximum")) == (0, 1), (where, name)


def test_vehicle_effects_are_exactly_those_of_measured_data():
    effects = schemas.load_schema("vehicle")["properties"]["effects"]
    assert effects["additionalProperties"] is False
    assert effects.get("required", []) == []
    assert set(effects["properties"]) == set(mv.EFFECT_PARAMETERS)
    for name, parameters in mv.EFFECT_PARAMETERS.items():
        sub = effects["properties"][name]
        assert sub["additionalProperties"] is False, name
        assert "patternProperties" not in sub, name
        assert set(sub["properties"]) == set(parameters), name
        assert set(sub["required"]) == set(parameters), name
        for param, length in parameters.items():
            p = sub["properties"][param]
            if length is None:
                assert p["type"] == "number", (name, param)
            else:
                assert p["type"] == "array" and p["minItems"] == p["maxItems"] == length, (name, param)


def test_example_effects_cover_every_effect():
    assert set(mv.EFFECTS_EXAMPLE) == set(mv.EFFECT_PARAMETERS)
    for name, parameters in mv.EFFECT_PARAMETERS.items():
        assert set(mv.EFFECTS_EXAMPLE[name]) == set(parameters)


def test_ekf_effect_names_are_the_effect_names():
    controller = schemas.load_schema("controller")
    items = controller["properties"]["ekf"]["properties"]["process_model_includes"]["items"]
    assert set(items["enum"]) == set(mv.EFFECT_PARAMETERS)


# ---------------------------------------------------------------------------
# the shipped files


@pytest.mark.parametrize("kind", KINDS)
def test_shipped_file_validates(kind):
    document = mv.shipped(kind)
    plain_validator(kind).validate(document)
    errors = list(schemas.validator(kind).iter_errors(document))
    assert not errors, [e.message for e in errors]
    schemas.validate(document, kind)
    schemas.validate(mv.SHIPPED_FILES[kind], kind)  # from the path, strict JSON


@pytest.mark.parametrize("v", mv.VALID_VARIANTS, ids=[v.id for v in mv.VALID_VARIANTS])
def test_valid_variant_validates(v):
    document = v.build()
    plain_validator(v.kind).validate(document)
    schemas.validate(document, v.kind)


# ---------------------------------------------------------------------------
# the malformed variants


def test_enough_malformed_variants_per_kind():
    ids = [v.id for v in mv.MALFORMED_VARIANTS]
    assert len(ids) == len(set(ids)), "variant ids must be unique"
    for kind in KINDS:
        assert len(mv.of_kind(mv.MALFORMED_VARIANTS, (kind,))) >= 10, kind
    names = {v.name for v in mv.MALFORMED_VARIANTS}
    for needed in ("unknown-top-key", "wrong-schema-id", "short-vector"):
        assert needed in names
    for kind in mv.LOADER_KINDS:
        mine = mv.of_kind(mv.MALFORMED_VARIANTS, (kind,))
        assert any(v.nonfinite for v in mine), f"{kind}: no NaN variant"
        assert any(v.name.startswith("unknown-key") for v in mine), f"{kind}: no deep unknown key"
        assert any(v.name.startswith("missing") for v in mine), f"{kind}: no missing key"


def _json_type(value):
    return "bool" if isinstance(value, bool) else "number" if isinstance(value, (int, float)) else type(value).__name__


def _differences(a, b, at=()):
    """Key paths where two documents differ (a whole container when its shape differs)."""
    if _json_type(a) != _json_type(b):
        yield at
    elif isinstance(a, dict):
        for key in sorted(set(a) | set(b)):
            if key not in a or key not in b:
                yield at + (key,)
            else:
                yield from _differences(a[key], b[key], at + (key,))
    elif isinstance(a, list):
        if len(a) != len(b):
            yield at
        else:
            for i, (x, y) in enumerate(zip(a, b)):
                yield from _differences(x, y, at + (i,))
    elif a != b:
        yield at


@pytest.mark.parametrize("v", mv.MALFORMED_VARIANTS, ids=[v.id for v in mv.MALFORMED_VARIANTS])
def test_variant_changes_the_shipped_file_only_at_its_path(v):
    changed = list(_differences(mv.shipped(v.kind), v.build()))
    assert changed, f"{v} is the shipped file"
    allowed = (v.path, *v.also)
    for at in changed:
        assert any(is_prefix(at, p) or is_prefix(p, at) for p in allowed), (at, allowed)


@pytest.mark.parametrize("v", mv.MALFORMED_VARIANTS, ids=[v.id for v in mv.MALFORMED_VARIANTS])
def test_malformed_variant_refused_by_schema(v):
    document = v.build()
    errors = list(schemas.validator(v.kind).iter_errors(document))
    assert errors, f"{v} was accepted"
    allowed = {v.path, *v.also}
    # the reported error names the mutated key ...
    best = schemas.primary_error(errors)
    assert schemas.key_path(best) in allowed, (schemas.key_path(best), best.message)
    # ... and nothing else is wrong: every error is at the key or at an
    # enclosing object (a oneOf or a container-level check above it)
    for e in errors:
        at = schemas.key_path(e)
        assert at in allowed or any(is_prefix(at, a) for a in allowed), (at, e.message)
    # jsonschema's own path reporting agrees with the key path
    if all(isinstance(p, int) or IDENT.match(p) for p in best.absolute_path):
        assert best.json_path == schemas.json_path(tuple(best.absolute_path))
    assert is_prefix(tuple(best.absolute_path), schemas.key_path(best))


@pytest.mark.parametrize("v", mv.MALFORMED_VARIANTS, ids=[v.id for v in mv.MALFORMED_VARIANTS])
def test_malformed_variant_refused_by_plain_draft_2020_12(v):
    """Plain draft 2020-12 (no custom number check) refuses all but the
    non-finite variants; those cannot even be written as JSON."""
    document = v.build()
    if v.nonfinite:
        with pytest.raises(ValueError):
            json.dumps(document, allow_nan=False)
        with pytest.raises(ValueError, match="non-finite"):
            schemas.loads_document(json.dumps(document, allow_nan=True))
        return
    errors = list(plain_validator(v.kind).iter_errors(document))
    assert errors, f"{v} was accepted"
    assert schemas.key_path(schemas.primary_error(errors)) in {v.path, *v.also}


@pytest.mark.parametrize("v", mv.MALFORMED_VARIANTS, ids=[v.id for v in mv.MALFORMED_VARIANTS])
def test_validate_raises_value_error_naming_the_path(v):
    with pytest.raises(schemas.SchemaValidationError) as excinfo:
        schemas.validate(v.build(), v.kind)
    err = excinfo.value
    assert isinstance(err, ValueError)
    allowed = {mv.dotted(p) for p in (v.path, *v.also)}
    assert err.dotted_path in allowed
    assert err.json_path == schemas.json_path(err.path)
    assert err.dotted_path in str(err)
    assert str(err).startswith(f"{v.kind}: ")


@pytest.mark.parametrize("v", [v for v in mv.MALFORMED_VARIANTS if not v.nonfinite],
                         ids=[v.id for v in mv.MALFORMED_VARIANTS if not v.nonfinite])
def test_validate_from_file_refuses(v, tmp_path):
    path = tmp_path / f"{v.kind}.json"
    path.write_text(json.dumps(v.build(), indent=2))
    with pytest.raises(schemas.SchemaValidationError) as excinfo:
        schemas.validate(path, v.kind)
    assert excinfo.value.dotted_path in {mv.dotted(p) for p in (v.path, *v.also)}


# ---------------------------------------------------------------------------
# the helper


def test_dotted_and_json_paths():
    path = ("engines", "mounts", 1, "position_body_m")
    assert schemas.dotted_path(path) == mv.dotted(path) == "engines.mounts[1].position_body_m"
    assert schemas.json_path(path) == "$.engines.mounts[1].position_body_m"
    assert schemas.dotted_path(()) == "" and schemas.json_path(()) == "$"
    assert schemas.json_path((0, "a")) == "$[0].a"


def test_nan_passes_plain_range_checks_but_not_the_strict_validator():
    # why the strict validator exists: every comparison with NaN is false
    schema = {"type": "number", "exclusiveMinimum": 0, "maximum": 1}
    assert Draft202012Validator(schema).is_valid(float("nan"))
    assert not schemas.StrictValidator(schema).is_valid(float("nan"))
    assert not schemas.StrictValidator(schema).is_valid(float("inf"))
    assert schemas.StrictValidator(schema).is_valid(0.5)
    assert schemas.StrictValidator({"type": "number"}).is_valid(10**400)
    assert not schemas.StrictValidator({"type": "number"}).is_valid(True)


def test_load_document_is_strict(tmp_path):
    for token in ("NaN", "Infinity", "-Infinity"):
        path = tmp_path / "bad.json"
        path.write_text('{"a": %s}' % token)
        with pytest.raises(ValueError, match="non-finite") as excinfo:
            schemas.load_document(path)
        assert str(path) in str(excinfo.value)
    path = tmp_path / "dup.json"
    path.write_text('{"a": 1, "a": 2}')
    with pytest.raises(ValueError, match="duplicate key 'a'"):
        schemas.load_document(path)


def test_unknown_kind_is_refused():
    with pytest.raises(ValueError, match="unknown schema kind"):
        schemas.schema_path("rocket")


def test_missing_schema_directory_gives_a_clear_error(monkeypatch, tmp_path):
    monkeypatch.setattr(schemas, "SCHEMA_DIR", tmp_path / "nowhere")
    with pytest.raises(schemas.SchemaNotFoundError, match="package data is incomplete") as excinfo:
        schemas.schema_path("vehicle")
    assert isinstance(excinfo.value, FileNotFoundError)
    assert "vehicle.schema.json" in str(excinfo.value)


def test_schema_dir_is_the_package_data_of_the_checkout_in_an_editable_install():
    # the tests run against the editable install (make setup): no copy, the checkout's own schemas
    assert resources.origin() == "checkout"
    assert schemas.SCHEMA_DIR == resources.json_schema_dir() == mv.REPO / "schemas" / "json"


def test_load_schema_returns_independent_copies():
    a = schemas.load_schema("vehicle")
    a["properties"].clear()
    assert schemas.load_schema("vehicle")["properties"]


def test_validation_error_lists_every_error():
    document = mv.shipped("vehicle")
    document["mass"]["structure"]["mass_kg"] = -1.0
    document["site"]["latitude_deg"] = 91.0
    with pytest.raises(schemas.SchemaValidationError) as excinfo:
        schemas.validate(document, "vehicle")
    listed = [p for p, _ in excinfo.value.errors]
    assert set(listed) == {"mass.structure.mass_kg", "site.latitude_deg"}
    assert all(p in str(excinfo.value) for p in listed)
