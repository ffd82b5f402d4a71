"""Loading the project's input files (vehicle, controller, scenario).

Every file is validated by the C++ core's strict loaders: an unknown key, a
missing key or a value out of its physical range raises `InputError` whose
message names the file and the dotted key path (`mass.structure.mass_kg`,
`engines.mounts[1].position_body_m`).
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Union

from vtvl import _core, resources
from vtvl._core import InputError

PathOrDict = Union[str, Path, dict]

PAPER_DIR = resources.paper_dir()


def default_path(kind: str) -> Path:
    """The shipped default file of a kind: jobs/paper/{vehicle,controller,scenario,results}.json
    (in the package data, see vtvl.resources)."""
    return PAPER_DIR / f"{kind}.json"


def _find_non_finite(obj: Any, path: str = "") -> str | None:
    if isinstance(obj, float) and not math.isfinite(obj):
        return path
    if isinstance(obj, dict):
        for k, v in obj.items():
            p = _find_non_finite(v, f"{path}.{k}" if path else str(k))
            if p is not None:
                return p
    if isinstance(obj, (list, tuple)):
        for i, v in enumerate(obj):
            p = _find_non_finite(v, f"{path}[{i}]")
            if p is not None:
                return p
    return None


def read_json_source(source: PathOrDict, kind: str) -> tuple[str, str, dict]:
    """(json_text, label, document) of a path or an in-memory dict."""
    if isinstance(source, dict):
        label = f"<{kind}>"
        bad = _find_non_finite(source)
        if bad is not None:
            raise InputError(f"{label}: {bad}: must be finite (NaN or infinity given)")
        return json.dumps(source), label, source
    path = Path(source)
    label = str(path)
    try:
        text = path.read_text()
    except OSError as e:
        raise InputError(f"{label}: cannot read file: {e.strerror}") from None
    try:
        doc = json.loads(text, parse_constant=lambda c: float("nan"))
    except json.JSONDecodeError as e:
        raise InputError(f"{label}: not valid JSON: {e}") from None
    bad = _find_non_finite(doc)
    if bad is not None:
        raise InputError(f"{label}: {bad}: must be finite (NaN or infinity given)")
    return text, label, doc


@dataclass
class ControllerFile:
    """A validated controller file (vtvl.controller/1)."""
    data: dict
    label: str
    json_text: str


@dataclass
class ScenarioFile:
    """A validated scenario file (vtvl.scenario/1)."""
    data: dict
    label: str
    json_text: str


def load_vehicle(source: PathOrDict = None, *, gravity_m_s2: float = 9.80665, drag: bool = True) -> "_core.Vehicle":
    """Load and validate a vehicle file (path or dict); returns the model."""
    text, label, doc = read_json_source(source if source is not None else default_path("vehicle"), "vehicle")
    v = _core.Vehicle(text, label, gravity_m_s2, drag)
    return v


def load_vehicle_dict(source: PathOrDict = None) -> dict:
    """The vehicle document itself (validated), for editing and re-loading."""
    _, _, doc = read_json_source(source if source is not None else default_path("vehicle"), "vehicle")
    load_vehicle(doc)
    return doc


def load_controller(source: PathOrDict = None) -> ControllerFile:
    """Load and validate a controller file (path or dict)."""
    text, label, doc = read_json_source(source if source is not None else default_path("controller"), "controller")
    _core.validate_controller(text, label)
    return ControllerFile(doc, label, text)


def load_scenario(source: PathOrDict = None) -> ScenarioFile:
    """Load and validate a scenario file (path or dict)."""
    text, label, doc = read_json_source(source if source is not None else default_path("scenario"), "scenario")
    _core.validate_scenario(text, label)
    return ScenarioFile(doc, label, text)
