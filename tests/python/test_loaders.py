"""The core's loaders against the shipped files and the malformed variants.

Contract: ``vtvl.load_vehicle``, ``vtvl.load_controller`` and
``vtvl.load_scenario`` take a path (str) or a parsed dict; a malformed input
raises ``vtvl.InputError`` (a ``ValueError``) whose message contains the
dotted key path of the offending key (``mass.structure.mass_kg``,
``engines.mounts[1].position_body_m``). The variants are those the JSON
Schemas refuse (malformed_variants.py), so the schemas and the loaders are
held to one contract.
"""
from __future__ import annotations

import json

import pytest

import malformed_variants as mv

LOADERS = {"vehicle": "load_vehicle", "controller": "load_controller", "scenario": "load_scenario"}
assert set(LOADERS) == set(mv.LOADER_KINDS)

MALFORMED = mv.of_kind(mv.MALFORMED_VARIANTS, mv.LOADER_KINDS)
VALID = mv.of_kind(mv.VALID_VARIANTS, mv.LOADER_KINDS)


@pytest.fixture(scope="module")
def vtvl():
    # imported here, not at module level, so that a missing build fails these
    # tests one by one instead of breaking the collection of the whole suite
    import vtvl as module

    return module


def loader(vtvl, kind):
    name = LOADERS[kind]
    fn = getattr(vtvl, name, None)
    assert callable(fn), f"vtvl.{name} is missing"
    return fn


def assert_names_key(message: str, v: mv.Variant) -> None:
    keys = v.acceptable_dotted_keys
    assert any(k in message for k in keys), f"message {message!r} names none of {keys}"


def test_input_error_is_a_value_error(vtvl):
    assert issubclass(vtvl.InputError, ValueError)


@pytest.mark.parametrize("kind", mv.LOADER_KINDS)
def test_shipped_file_loads_from_path(vtvl, kind):
    assert loader(vtvl, kind)(str(mv.SHIPPED_FILES[kind])) is not None


@pytest.mark.parametrize("kind", mv.LOADER_KINDS)
def test_shipped_file_loads_from_dict(vtvl, kind):
    document = mv.shipped(kind)
    assert loader(vtvl, kind)(document) is not None
    assert document == mv.shipped(kind), "the loader must not change its input"


@pytest.mark.parametrize("v", VALID, ids=[v.id for v in VALID])
def test_valid_variant_loads(vtvl, v):
    assert loader(vtvl, v.kind)(v.build()) is not None


@pytest.mark.parametrize("v", MALFORMED, ids=[v.id for v in MALFORMED])
def test_malformed_variant_refused_from_dict(vtvl, v):
    with pytest.raises(vtvl.InputError) as excinfo:
        loader(vtvl, v.kind)(v.build())
    assert_names_key(str(excinfo.value), v)


@pytest.mark.parametrize("v", MALFORMED, ids=[v.id for v in MALFORMED])
def test_malformed_variant_refused_from_file(vtvl, v, tmp_path):
    path = tmp_path / f"{v.kind}-{v.name}.json"
    # allow_nan: the non-finite variants become NaN/Infinity tokens, which are
    # not JSON; the loader must refuse them too (a parse error names no key)
    path.write_text(json.dumps(v.build(), indent=2, allow_nan=True))
    with pytest.raises(vtvl.InputError) as excinfo:
        loader(vtvl, v.kind)(str(path))
    message = str(excinfo.value)
    assert path.name in message, f"message {message!r} does not name the file"
    if not v.nonfinite:
        assert_names_key(message, v)
