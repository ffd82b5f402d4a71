"""The study file (vtvl.study/1): pydantic models, loading, design paths.

A study file names a base vehicle, controller and scenario (paths relative to
the study file, or inline documents), the scenario label that fixes the plant
configuration, the Monte Carlo seeds, the design variables as paths into the
vehicle or controller (``vehicle.engines.count``,
``controller.nmpc.weights.output.position[2]``, ``vehicle.fuel.tanks[1].fraction``),
the objectives and constraints, a Pareto request and the optimizer settings.

Loading runs three checks, each refusing the file with a
:class:`StudyFileError` naming the field path (``variables[2].path``,
``variables[0].upper``, ``pareto.weighted_sum.weights[1][0]``):

1. the JSON Schema ``schemas/json/study.schema.json`` (unknown keys, types:
   a non-numeric weight);
2. the pydantic models below (the same shapes, typed);
3. the meaning: every path exists in the base document, bounds are not empty
   (``lower < upper``), log-scaled bounds are positive, weights fit the
   objectives.

:func:`load_study` returns a :class:`ResolvedStudy`: the file with every base
document read and inlined (``resolved_doc``, what the store keeps and hashes,
so a worker needs no file system) and the design map
(:meth:`ResolvedStudy.design_documents`) from variable values to the vehicle
and controller documents of one design.
"""
from __future__ import annotations

import copy
import hashlib
import json
import math
import re
from pathlib import Path
from typing import Any, Literal, Optional, Union

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from vtvl import resources
from vtvl._core import InputError

SCHEMA_ID = "vtvl.study/1"
SCHEMA_FILE = resources.json_schema("study")
DEFAULT_EVALUATOR = "vtvl.study.evaluate:closed_loop"

#: per-seed metrics of the closed-loop evaluator (vtvl.simulate)
CLOSED_LOOP_METRICS = {
    "landing_error_xy_m", "fuel_used_kg", "rms_position_error_m", "stable", "fuel_used_fraction", "min_fuel_kg",
    "max_tilt_deg", "peak_gimbal_x_deg", "peak_gimbal_y_deg", "peak_gimbal_z_deg", "max_body_rate_deg_s",
    "max_position_error_m", "touchdown_speed_m_s", "final_vertical_speed_m_s", "qp_iterations_median",
    "qp_iterations_p99", "sqp_iterations_median", "sqp_iterations_p99", "solve_time_median_s", "solve_time_p99_s",
    "controller_failures", "t_end_s",
}
#: per-seed metrics of the flight-test landing (landing mode flight_test): a paper_compat flight has no touchdown
TOUCHDOWN_METRICS = {"touchdown_error_xy_m", "rest_error_xy_m", "touchdown_v_down_m_s", "touchdown_v_horizontal_m_s",
                     "touchdown_tilt_deg", "detection_delay_s", "fuel_to_touchdown_kg", "fuel_excess_over_hover_kg"}
CLOSED_LOOP_METRICS |= TOUCHDOWN_METRICS
#: quantities of the design itself (no flight), computed once per design
DESIGN_QUANTITIES = {"thrust_to_weight"}
#: wall-clock quantities: reported, never allowed to drive a result that must repeat
TIMING_METRICS = {"solve_time_median_s", "solve_time_p99_s"}
#: measured totals that describe the listed engines; dropped from a modified vehicle
DRY_KEYS = ("dry_kg", "dry_includes_engines", "cg_dry_body_m", "inertia_dry_kgm2")
#: held-out validation seeds of a study that names none: 20 seeds from 1000 up, training seeds skipped
VALIDATION_COUNT = 20
VALIDATION_START = 1000
#: per-seed metrics that are booleans (the probability constraint's quantities)
BOOLEAN_METRICS = {"stable"}


def default_validation_seeds(training: list[int], count: int = None, start: int = None) -> list[int]:
    """VALIDATION_COUNT seeds from VALIDATION_START up, skipping the training seeds."""
    count = VALIDATION_COUNT if count is None else count
    s = VALIDATION_START if start is None else start
    train, out = set(int(x) for x in training), []
    while len(out) < count:
        if s not in train:
            out.append(s)
        s += 1
    return out


class StudyFileError(InputError):
    """A study file refused; ``path`` is the dotted field path."""

    def __init__(self, label: str, path: str, message: str):
        self.label, self.path, self.reason = label, path, message
        super().__init__(f"{label}: {path or '<document>'}: {message}")


# ---------------------------------------------------------------------------------------------- models

class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid")


class FuelTank(_Model):
    name: str
    position_body_m: list[float]
    fraction: Optional[float] = None


class Base(_Model):
    vehicle: Union[str, dict, None] = None
    controller: Union[str, dict, None] = None
    scenario: Union[str, dict, None] = None
    scenario_label: str
    estimator: Literal["ekf", "truth"] = "ekf"
    nmpc_method: Literal["", "sqp", "rti"] = ""
    landing_mode: Literal["", "flight_test", "paper_compat"] = ""  # '' = the scenario file's landing.mode
    duration_s: Optional[float] = None
    compute_delay_s: float = 0.01
    fuel_tanks: Optional[list[FuelTank]] = None


class Binding(_Model):
    path: str
    factor: float = 1.0
    offset: float = 0.0
    mode: Optional[Literal["set", "scale"]] = None


class Variable(_Model):
    name: str
    path: Optional[str] = None
    paths: Optional[list[Union[str, Binding]]] = None
    mode: Literal["set", "scale"] = "set"
    type: Literal["continuous", "integer"] = "continuous"
    values: Optional[list[int]] = None
    lower: Optional[float] = None
    upper: Optional[float] = None
    scale: Literal["linear", "log"] = "linear"
    initial: Optional[float] = None
    fd_step: Optional[float] = None

    def bindings(self) -> list[Binding]:
        out = [Binding(path=self.path)] if self.path is not None else []
        for b in self.paths or []:
            out.append(Binding(path=b) if isinstance(b, str) else b)
        return [b if b.mode is not None else b.model_copy(update={"mode": self.mode}) for b in out]


class Objective(_Model):
    metric: str
    statistic: Literal["mean", "p90", "cvar90", "max", "min"] = "mean"
    scale: float = 1.0


class Constraint(_Model):
    name: Optional[str] = None
    quantity: str
    statistic: Literal["mean", "p90", "p95", "cvar90", "max", "min", "all", "probability"] = "mean"
    lower: Union[float, str, None] = None
    upper: Union[float, str, None] = None
    scale: Optional[float] = None
    confidence: float = 0.95

    @property
    def label(self) -> str:
        return self.name or self.quantity


class WeightedSum(_Model):
    weights: Optional[list[list[float]]] = None
    divisions: Optional[int] = None


class EpsilonPoint(_Model):
    minimize: str
    limits: dict[str, float]


class Pareto(_Model):
    weighted_sum: Optional[WeightedSum] = None
    epsilon: list[EpsilonPoint] = Field(default_factory=list)
    reference_point: Optional[list[float]] = None
    select_weights: Optional[list[float]] = None


class Optimizer(_Model):
    algorithm: Literal["LD_SLSQP", "LN_COBYLA", "LN_BOBYQA"] = "LD_SLSQP"
    max_evaluations: int = 40
    ftol_rel: float = 1e-4
    ftol_abs: float = 0.0
    xtol_rel: float = 1e-4
    fd_step: Optional[float] = None
    fd_difference: Literal["forward", "central"] = "forward"
    gtol: float = 1e-3
    constraint_tol: float = 1e-6
    random_seed: int = 0
    seeds: Optional[list[int]] = None


class Export(_Model):
    controller_file: Optional[str] = None
    vehicle_file: Optional[str] = None


class Study(_Model):
    schema_: Literal["vtvl.study/1"] = Field(alias="schema")
    name: str
    notes: Optional[str] = None
    base: Base
    seeds: Optional[list[int]] = None
    validation_seeds: Optional[list[int]] = None
    evaluator: str = DEFAULT_EVALUATOR
    variables: list[Variable]
    objectives: list[Objective]
    constraints: list[Constraint] = Field(default_factory=list)
    pareto: Pareto = Field(default_factory=Pareto)
    optimizer: Optimizer = Field(default_factory=Optimizer)
    export: Optional[Export] = None

    @property
    def monte_carlo_seeds(self) -> list[int]:
        return list(self.seeds or self.optimizer.seeds or [0])

    @property
    def heldout_seeds(self) -> list[int]:
        """The validation seeds: the study's, or the default (VALIDATION_COUNT seeds from VALIDATION_START
        up that are not training seeds)."""
        if self.validation_seeds is not None:
            return list(self.validation_seeds)
        return default_validation_seeds(self.monte_carlo_seeds)

    @property
    def continuous(self) -> list[Variable]:
        return [v for v in self.variables if v.type == "continuous"]

    @property
    def integers(self) -> list[Variable]:
        return [v for v in self.variables if v.type == "integer"]


# ---------------------------------------------------------------------------------------------- paths

_TOKEN = re.compile(r"([^.\[\]]+)|\[(\d+)\]")


def parse_path(path: str) -> tuple[str, list[Union[str, int]]]:
    """'controller.nmpc.weights.output.position[2]' -> ('controller', ['nmpc', ..., 'position', 2])."""
    if not isinstance(path, str) or not re.fullmatch(r"[A-Za-z_]\w*(\.[A-Za-z_]\w*|\[\d+\])*", path):
        raise ValueError(f"{path!r} is not a dotted key path (name.name[index]...)")
    parts: list[Union[str, int]] = []
    for m in _TOKEN.finditer(path):
        parts.append(m.group(1) if m.group(1) is not None else int(m.group(2)))
    root = parts.pop(0)
    if root not in ("vehicle", "controller"):
        raise ValueError(f"{path!r} must start with 'vehicle.' or 'controller.'")
    if not parts:
        raise ValueError(f"{path!r} names a whole document")
    return str(root), parts


def _walk(doc: Any, parts: list, root: str) -> tuple[Any, Union[str, int]]:
    """(container, last key) of a path; ValueError naming where it breaks."""
    node, here = doc, root
    for i, key in enumerate(parts):
        last = i == len(parts) - 1
        if isinstance(key, int):
            if not isinstance(node, list):
                raise ValueError(f"{here} is not an array")
            if key >= len(node):
                raise ValueError(f"{here} has {len(node)} elements, no index {key}")
            if last:
                return node, key
            node, here = node[key], f"{here}[{key}]"
        else:
            if not isinstance(node, dict):
                raise ValueError(f"{here} is not an object")
            if key not in node:
                raise ValueError(f"no key {key!r} at {here}")
            if last:
                return node, key
            node, here = node[key], f"{here}.{key}"
    raise ValueError("empty path")  # pragma: no cover


def get_path(docs: dict, path: str) -> Any:
    root, parts = parse_path(path)
    container, key = _walk(docs[root], parts, root)
    return container[key]


def _is_number(x: Any) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def _scaled(base: Any, factor: float) -> Any:
    if _is_number(base):
        return base * factor
    if isinstance(base, list):
        return [_scaled(b, factor) for b in base]
    raise ValueError("only numbers and arrays of numbers can be scaled")


def set_path(docs: dict, binding: Binding, x: float, integer: bool = False) -> None:
    root, parts = parse_path(binding.path)
    container, key = _walk(docs[root], parts, root)
    if binding.mode == "scale":
        container[key] = _scaled(container[key], binding.factor * x + binding.offset)
    else:
        value = binding.offset + binding.factor * x
        container[key] = int(round(value)) if integer else float(value)


# ---------------------------------------------------------------------------------------------- loading

def _schema_errors(doc: Any) -> list[tuple[str, str]]:
    from vtvl.schemas import StrictValidator, dotted_path, key_path, primary_error, _message
    from jsonschema import Draft202012Validator
    schema = json.loads(SCHEMA_FILE.read_text())
    errors = list(StrictValidator(schema, format_checker=Draft202012Validator.FORMAT_CHECKER).iter_errors(doc))
    if not errors:
        return []
    first = primary_error(errors)
    # oneOf/anyOf: report the deepest branch error (the field itself)
    while first.context:
        first = min(first.context, key=lambda e: -len(e.absolute_path))
    return [(dotted_path(key_path(first)), _message(first))]


def _loc_path(loc: tuple) -> str:
    from vtvl.schemas import dotted_path
    clean = [p for p in loc if not (isinstance(p, str) and (p in ("str", "dict", "float", "int", "Binding")
                                                           or p.startswith("function-")))]
    return dotted_path(["schema" if p == "schema_" else p for p in clean])


def _read_doc(source: Any, base_dir: Path, kind: str, label: str, field: str) -> tuple[dict, Optional[Path]]:
    from vtvl.files import read_json_source
    if isinstance(source, dict):
        return copy.deepcopy(source), None
    path = Path(source)
    if not path.is_absolute():
        path = (base_dir / path).resolve()
    try:
        _, _, doc = read_json_source(path, kind)
    except InputError as e:
        raise StudyFileError(label, field, str(e)) from None
    return doc, path


def study_hash(resolved_doc: dict) -> str:
    """sha256 of the canonical JSON of a resolved study (what identifies it in the store)."""
    return hashlib.sha256(canonical_json(resolved_doc).encode()).hexdigest()


def canonical_json(obj: Any) -> str:
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=False)


def json_safe(x: Any) -> Any:
    """JSON-safe: non-finite floats become None, recursively, keys strings (exports, responses, results
    never carry NaN)."""
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if isinstance(x, dict):
        return {str(k): json_safe(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [json_safe(v) for v in x]
    return x


class ResolvedStudy:
    """A validated study with its base documents read (see :func:`load_study`)."""

    def __init__(self, study: Study, resolved_doc: dict, docs: dict, label: str, base_dir: Path):
        self.study, self.resolved_doc, self.label, self.base_dir = study, resolved_doc, label, base_dir
        self.vehicle, self.controller, self.scenario = docs["vehicle"], docs["controller"], docs["scenario"]
        self.hash = study_hash(resolved_doc)
        self.export: Optional[Export] = None  # output locations (not hashed)

    @property
    def name(self) -> str:
        return self.study.name

    def base_documents(self) -> dict:
        return {"vehicle": copy.deepcopy(self.vehicle), "controller": copy.deepcopy(self.controller)}

    def design_documents(self, values: dict) -> dict:
        """{'vehicle': doc, 'controller': doc} of one design (values: variable name -> physical value)."""
        docs = self.base_documents()
        for v in self.study.variables:
            if v.name not in values:
                raise KeyError(f"design lacks variable {v.name!r}")
            for b in v.bindings():
                set_path(docs, b, values[v.name], integer=v.type == "integer")
        return docs

    def baseline_values(self) -> dict:
        """The variables' values in the base documents as they are: the study's baseline design, which the
        held-out validation flies beside every optimum (its documents are the base documents, unmodified)."""
        docs = self.base_documents()
        out: dict = {}
        for v in self.study.variables:
            b = v.bindings()[0]
            base = get_path(docs, b.path)
            if b.mode == "scale":
                x = 1.0
            elif _is_number(base) and b.factor != 0:
                x = (base - b.offset) / b.factor
            else:
                x = math.nan
            out[v.name] = int(round(x)) if v.type == "integer" and math.isfinite(x) else float(x)
        return out

    def initial_values(self) -> dict:
        """Start point of the continuous variables (physical units)."""
        out = {}
        docs = self.base_documents()
        for v in self.study.continuous:
            x0 = v.initial
            if x0 is None:
                b = v.bindings()[0]
                base = get_path(docs, b.path)
                if b.mode == "set" and _is_number(base) and b.factor != 0:
                    x0 = (base - b.offset) / b.factor
                elif b.mode == "scale":
                    x0 = 1.0
                else:
                    x0 = math.sqrt(v.lower * v.upper) if v.scale == "log" else 0.5 * (v.lower + v.upper)
            out[v.name] = min(max(float(x0), v.lower), v.upper)
        return out

    def bound_value(self, bound: Union[float, str, None], docs: dict) -> Optional[float]:
        if bound is None or _is_number(bound):
            return bound
        return float(get_path(docs, bound))


def load_study(source: Union[str, Path, dict], base_dir: Union[str, Path, None] = None) -> ResolvedStudy:
    """Read, validate and resolve a study file (path or dict); StudyFileError names the field."""
    from vtvl.files import default_path
    from vtvl.simulate import resolve_case

    if isinstance(source, dict):
        doc, label = copy.deepcopy(source), "<study>"
        base_dir = Path(base_dir) if base_dir is not None else Path.cwd()
    else:
        path = Path(source)
        label = str(path)
        try:
            from vtvl.schemas import loads_document
            doc = loads_document(path.read_text())
        except OSError as e:
            raise StudyFileError(label, "", f"cannot read file: {e.strerror}") from None
        except ValueError as e:
            raise StudyFileError(label, "", f"not valid JSON: {e}") from None
        base_dir = Path(base_dir) if base_dir is not None else path.resolve().parent

    errs = _schema_errors(doc)
    if errs:
        raise StudyFileError(label, errs[0][0], errs[0][1])
    try:
        study = Study.model_validate(doc)
    except ValidationError as e:
        err = e.errors()[0]
        raise StudyFileError(label, _loc_path(err["loc"]), err["msg"]) from None

    # base documents, read and inlined
    b = study.base
    vehicle, _ = _read_doc(b.vehicle if b.vehicle is not None else default_path("vehicle"), base_dir, "vehicle",
                           label, "base.vehicle")
    scenario, spath = _read_doc(b.scenario if b.scenario is not None else default_path("scenario"), base_dir,
                                "scenario", label, "base.scenario")
    if b.duration_s is not None:
        scenario["duration_s"] = float(b.duration_s)
    if b.scenario_label not in scenario.get("scenarios", {}):
        raise StudyFileError(label, "base.scenario_label",
                             f"no scenario named {b.scenario_label!r} (have {', '.join(scenario.get('scenarios', {}))})")
    if b.controller is not None:
        controller, _ = _read_doc(b.controller, base_dir, "controller", label, "base.controller")
    else:
        slabel = str(spath) if spath is not None else "<scenario>"
        try:
            _, _, ctrl_src, _ = resolve_case(scenario, slabel, b.scenario_label, None)
        except InputError as e:
            raise StudyFileError(label, "base.scenario_label", str(e)) from None
        controller, _ = _read_doc(ctrl_src, base_dir, "controller", label, "base.controller")

    modifies_vehicle = bool(b.fuel_tanks) or any(bd.path.startswith("vehicle.")
                                                 for v in study.variables for bd in v.bindings())
    if b.fuel_tanks:
        n = len(b.fuel_tanks)
        vehicle.setdefault("fuel", {})["tanks"] = [
            {"name": t.name, "position_body_m": [float(c) for c in t.position_body_m],
             "fraction": float(t.fraction) if t.fraction is not None else 1.0 / n} for t in b.fuel_tanks]
    if modifies_vehicle:
        for k in DRY_KEYS:
            vehicle.get("mass", {}).pop(k, None)
    docs = {"vehicle": vehicle, "controller": controller, "scenario": scenario}
    _check_meaning(study, docs, label)

    resolved = copy.deepcopy(doc)
    resolved["base"] = {k: v for k, v in resolved["base"].items() if k not in ("vehicle", "controller", "scenario",
                                                                             "fuel_tanks", "duration_s")}
    resolved["base"].update({"vehicle": vehicle, "controller": controller, "scenario": scenario})
    resolved["seeds"] = study.monte_carlo_seeds
    resolved["validation_seeds"] = study.heldout_seeds
    resolved.get("optimizer", {}).pop("seeds", None)
    resolved.pop("export", None)  # where to write results is not part of what is computed
    rs = ResolvedStudy(Study.model_validate(resolved), resolved, docs, label, base_dir)
    rs.export = study.export
    return rs


def _check_meaning(study: Study, docs: dict, label: str) -> None:
    names = set()
    for i, v in enumerate(study.variables):
        here = f"variables[{i}]"
        if v.name in names:
            raise StudyFileError(label, f"{here}.name", f"duplicate variable name {v.name!r}")
        names.add(v.name)
        if v.path is None and not v.paths:
            raise StudyFileError(label, here, "needs 'path' or 'paths'")
        bindings = v.bindings()
        for j, bd in enumerate(bindings):
            field = f"{here}.path" if (v.path is not None and j == 0) else \
                f"{here}.paths[{j - (1 if v.path is not None else 0)}]"
            try:
                value = get_path(docs, bd.path)
            except ValueError as e:
                raise StudyFileError(label, field, f"unknown path {bd.path!r}: {e}") from None
            if bd.mode == "scale":
                ok = _is_number(value) or (isinstance(value, list) and
                                           all(_is_number(x) or (isinstance(x, list) and all(map(_is_number, x)))
                                               for x in value))
            else:
                ok = _is_number(value)
            if not ok:
                raise StudyFileError(label, field, f"{bd.path!r} holds {type(value).__name__}, not a number"
                                     + (" or an array of numbers" if bd.mode == "scale" else ""))
            if v.type == "integer" and (bd.mode != "set" or not isinstance(value, int)):
                raise StudyFileError(label, field, f"an integer variable needs an integer key; {bd.path!r} is not one")
        if v.type == "integer":
            if not v.values:
                if v.lower is None or v.upper is None:
                    raise StudyFileError(label, f"{here}.values", "an integer variable needs 'values' "
                                         "(or integer lower and upper)")
                if v.lower > v.upper or v.lower != int(v.lower) or v.upper != int(v.upper):
                    raise StudyFileError(label, f"{here}.lower", f"empty or non-integer range [{v.lower}, {v.upper}]")
                v.values = list(range(int(v.lower), int(v.upper) + 1))
            if len(set(v.values)) != len(v.values):
                raise StudyFileError(label, f"{here}.values", "duplicate values")
            continue
        if v.lower is None:
            raise StudyFileError(label, f"{here}.lower", "a continuous variable needs a lower bound")
        if v.upper is None:
            raise StudyFileError(label, f"{here}.upper", "a continuous variable needs an upper bound")
        if not v.lower < v.upper:
            raise StudyFileError(label, f"{here}.upper", f"empty bound: lower {v.lower} >= upper {v.upper}")
        if v.scale == "log" and v.lower <= 0:
            raise StudyFileError(label, f"{here}.lower", f"a log-scaled variable needs lower > 0, got {v.lower}")
        if v.initial is not None and not v.lower <= v.initial <= v.upper:
            raise StudyFileError(label, f"{here}.initial", f"{v.initial} outside [{v.lower}, {v.upper}]")
    if not study.continuous:
        raise StudyFileError(label, "variables", "at least one continuous variable is needed")

    closed_loop = study.evaluator == DEFAULT_EVALUATOR
    metrics = [o.metric for o in study.objectives]
    for i, o in enumerate(study.objectives):
        if closed_loop and o.metric not in CLOSED_LOOP_METRICS | DESIGN_QUANTITIES:
            raise StudyFileError(label, f"objectives[{i}].metric", f"unknown metric {o.metric!r}")
        if o.metric in TIMING_METRICS:
            raise StudyFileError(label, f"objectives[{i}].metric", "solve times are measured, not repeatable: "
                                 "they are reported, never optimised (use qp_iterations_p99)")
        if metrics.count(o.metric) > 1:
            raise StudyFileError(label, f"objectives[{i}].metric", f"duplicate objective {o.metric!r}")
        if o.metric in TOUCHDOWN_METRICS and study.base.landing_mode == "paper_compat":
            raise StudyFileError(label, f"objectives[{i}].metric", f"{o.metric!r} is a touchdown metric: "
                                 "base.landing_mode paper_compat flies no touchdown")
    for i, c in enumerate(study.constraints):
        here = f"constraints[{i}]"
        if closed_loop and c.quantity not in CLOSED_LOOP_METRICS | DESIGN_QUANTITIES:
            raise StudyFileError(label, f"{here}.quantity", f"unknown quantity {c.quantity!r}")
        if c.quantity in TIMING_METRICS:
            raise StudyFileError(label, f"{here}.quantity", "solve times are measured, not repeatable: use "
                                 "qp_iterations_p99 as the computational margin")
        if c.quantity in TOUCHDOWN_METRICS and study.base.landing_mode == "paper_compat":
            raise StudyFileError(label, f"{here}.quantity", f"{c.quantity!r} is a touchdown metric: "
                                 "base.landing_mode paper_compat flies no touchdown")
        if c.statistic == "all":
            if c.lower is not None or c.upper is not None:
                raise StudyFileError(label, f"{here}.statistic", "'all' takes no bounds (the metric must hold on "
                                     "every seed)")
        elif c.statistic == "probability":
            if not (_is_number(c.lower) and 0.0 < c.lower < 1.0) or c.upper is not None:
                raise StudyFileError(label, f"{here}.lower", "'probability' takes 'lower', the probability p in "
                                     "(0, 1) that the boolean quantity holds, and no 'upper'")
            if not 0.0 < c.confidence < 1.0:
                raise StudyFileError(label, f"{here}.confidence", f"{c.confidence} outside (0, 1)")
            if closed_loop and c.quantity not in BOOLEAN_METRICS:
                raise StudyFileError(label, f"{here}.quantity", f"{c.quantity!r} is not a boolean metric "
                                     f"({', '.join(sorted(BOOLEAN_METRICS))})")
        elif c.lower is None and c.upper is None:
            raise StudyFileError(label, here, "needs 'lower' or 'upper' (or statistic 'all')")
        for side in ("lower", "upper"):
            bound = getattr(c, side)
            if isinstance(bound, str):
                try:
                    value = get_path(docs, bound)
                except ValueError as e:
                    raise StudyFileError(label, f"{here}.{side}", f"unknown path {bound!r}: {e}") from None
                if not _is_number(value):
                    raise StudyFileError(label, f"{here}.{side}", f"{bound!r} is not a number")
        if c.lower is not None and c.upper is not None and _is_number(c.lower) and _is_number(c.upper) \
                and not c.lower < c.upper:
            raise StudyFileError(label, f"{here}.upper", f"empty bound: lower {c.lower} >= upper {c.upper}")
    if study.validation_seeds is not None:
        train = set(study.monte_carlo_seeds)
        seen: set = set()
        for k, s in enumerate(study.validation_seeds):
            if s in train:
                raise StudyFileError(label, f"validation_seeds[{k}]", f"seed {s} is also a training seed: held-out "
                                     "seeds must be disjoint from 'seeds'")
            if s in seen:
                raise StudyFileError(label, f"validation_seeds[{k}]", f"duplicate seed {s}")
            seen.add(s)
    p = study.pareto
    n = len(study.objectives)
    if p.weighted_sum is not None:
        for k, w in enumerate(p.weighted_sum.weights or []):
            if len(w) != n:
                raise StudyFileError(label, f"pareto.weighted_sum.weights[{k}]",
                                     f"{len(w)} weights for {n} objectives")
            if sum(w) <= 0:
                raise StudyFileError(label, f"pareto.weighted_sum.weights[{k}]", "weights sum to zero")
    for k, e in enumerate(p.epsilon):
        if e.minimize not in metrics:
            raise StudyFileError(label, f"pareto.epsilon[{k}].minimize", f"{e.minimize!r} is not an objective")
        for m in e.limits:
            if m not in metrics or m == e.minimize:
                raise StudyFileError(label, f"pareto.epsilon[{k}].limits.{m}",
                                     f"{m!r} is not another objective")
    for fld in ("reference_point", "select_weights"):
        val = getattr(p, fld)
        if val is not None and len(val) != n:
            raise StudyFileError(label, f"pareto.{fld}", f"{len(val)} values for {n} objectives")
