"""A study from an untrusted request: parsed, checked against the service's limits, resolved.

Beyond the study file's own validation (``vtvl.study.model.load_study``:
JSON Schema, pydantic, meaning), a submitted study may only name files
inside the service's ``files_root`` (relative paths start at
``study_dir``), only an allowed evaluator, and must stay within the
configured sizes (tasks, optimizer budget, seeds). Every refusal is a
:class:`SubmitError` with the field path, which the route turns into a 422.

Before any of that the parsed body itself is checked (:func:`check_document`):
nested at most ``MAX_DEPTH`` levels (a deeper one would exhaust the stack of
every recursive walk after it), and every string and key valid Unicode (JSON
admits a lone surrogate escape such as ``"\\ud800"``, which no UTF-8 store
can hold). Inline ``base.vehicle``, ``base.controller`` and ``base.scenario``
documents are validated by their own JSON Schemas here, at submit, so a
document of the wrong shape is a 422 naming its field and never reaches a
loader. Messages name files relative to the files root, never by their
absolute server path.
"""
from __future__ import annotations

import hashlib
from pathlib import Path
from typing import Any

from vtvl.service.config import ServiceConfig


MAX_DEPTH = 64  # containers inside containers; the shipped documents need 8


class SubmitError(ValueError):
    def __init__(self, path: str, message: str):
        self.path, self.message = path, message
        super().__init__(f"{path or '<body>'}: {message}")


def _key_path(parts: list) -> str:
    from vtvl.schemas import dotted_path
    return dotted_path(parts)


def check_document(doc: Any, max_depth: int = MAX_DEPTH) -> None:
    """Refuse a parsed body nested deeper than ``max_depth`` or holding a string that is not valid Unicode.

    Iterative (an explicit stack), so it is safe on any depth the JSON parser returned."""
    stack: list[tuple[Any, list, int]] = [(doc, [], 0)]
    while stack:
        node, path, depth = stack.pop()
        if isinstance(node, (dict, list)):
            if depth >= max_depth:
                raise SubmitError(_key_path(path), f"nested deeper than {max_depth} levels")
            items = node.items() if isinstance(node, dict) else enumerate(node)
            for k, v in items:
                if isinstance(k, str):
                    _check_text(k, path, f"key {_printable(k)}")
                stack.append((v, path + [k], depth + 1))
        elif isinstance(node, str):
            _check_text(node, path, "string")


def _printable(text: str) -> str:
    return ascii(text)[:80]


def _check_text(text: str, path: list, what: str) -> None:
    try:
        text.encode("utf-8")
    except UnicodeEncodeError as e:
        raise SubmitError(_key_path(path), f"{what} holds a lone surrogate ({text[e.start]!a} at {e.start}): "
                                           "not valid Unicode") from None


INLINE_KINDS = ("vehicle", "controller", "scenario")


def check_inline_documents(doc: Any) -> None:
    """Validate inline base documents by their JSON Schemas (vehicle, controller, scenario)."""
    from vtvl.schemas import SchemaValidationError, validate
    base = doc.get("base") if isinstance(doc, dict) else None
    if not isinstance(base, dict):
        return
    for kind in INLINE_KINDS:
        sub = base.get(kind)
        if not isinstance(sub, dict):
            continue
        try:
            validate(sub, kind)
        except SchemaValidationError as e:
            first = e.errors[0][1] if e.errors else str(e)
            raise SubmitError(f"base.{kind}" + (("." if not e.dotted_path.startswith("[") else "") + e.dotted_path
                                                if e.dotted_path else ""), first) from None


def relative_paths(text: str, cfg: ServiceConfig) -> str:
    """A message with the service's own directories turned into paths relative to the files root."""
    root = Path(cfg.files_root).resolve()
    for base in sorted({str(Path(cfg.study_dir).resolve()), str(root)}, key=len, reverse=True):
        rel = Path(base).relative_to(root).as_posix() if _inside(Path(base), root) else None
        text = text.replace(base + "/", "" if not rel or rel == "." else rel + "/")
        text = text.replace(base, rel if rel and rel != "." else ".")
    from vtvl.resources import install_root
    return text.replace(str(install_root()) + "/", "<server>/")


def _inside(p: Path, root: Path) -> bool:
    try:
        p.resolve().relative_to(root.resolve())
        return True
    except ValueError:
        return False


def _check_file(value: Any, base: Path, root: Path, field: str) -> None:
    if not isinstance(value, str):
        return
    p = Path(value)
    if p.is_absolute() or not _inside(base / p, root):
        raise SubmitError(field, f"{value!r} is outside the service's files; name a file under the files root, "
                                 "relative to the studies folder, or give the document inline")


def check_files(doc: Any, cfg: ServiceConfig) -> None:
    """Refuse any file the study would read outside files_root (base documents, a scenario's controller files)."""
    if not isinstance(doc, dict) or not isinstance(doc.get("base"), dict):
        return  # the schema check names the problem
    base, root, sdir = doc["base"], Path(cfg.files_root), Path(cfg.study_dir)
    for key in ("vehicle", "controller", "scenario"):
        _check_file(base.get(key), sdir, root, f"base.{key}")
    scen = base.get("scenario")
    if isinstance(scen, dict) and isinstance(scen.get("scenarios"), dict):
        from vtvl.files import default_path
        sbase = default_path("scenario").parent  # where an inline scenario's controller files resolve
        for label, case in scen["scenarios"].items():
            if isinstance(case, dict):
                _check_file(case.get("controller_file"), sbase, root,
                            f"base.scenario.scenarios.{label}.controller_file")


def check_limits(rs, n_tasks: int, cfg: ServiceConfig) -> None:
    st = rs.study
    if st.evaluator not in cfg.allowed_evaluators:
        raise SubmitError("evaluator", f"{st.evaluator!r} is not an evaluator this service runs "
                                       f"(allowed: {', '.join(cfg.allowed_evaluators)})")
    if st.optimizer.max_evaluations > cfg.max_evaluations_per_task or st.optimizer.max_evaluations < 1:
        raise SubmitError("optimizer.max_evaluations", f"{st.optimizer.max_evaluations} outside 1.."
                                                       f"{cfg.max_evaluations_per_task} (this service's limit)")
    if len(st.monte_carlo_seeds) > cfg.max_seeds:
        raise SubmitError("seeds", f"{len(st.monte_carlo_seeds)} seeds; this service runs at most {cfg.max_seeds}")
    if len(st.heldout_seeds) > cfg.max_seeds:
        raise SubmitError("validation_seeds", f"{len(st.heldout_seeds)} validation seeds; this service runs at most "
                                              f"{cfg.max_seeds}")
    if n_tasks > cfg.max_tasks_per_study:
        raise SubmitError("pareto", f"the study makes {n_tasks} tasks (integer values x Pareto points); this "
                                    f"service takes at most {cfg.max_tasks_per_study}")


def owner_hash(study_hash: str, owner: str) -> str:
    """A study's identity in the service's store: its content and who submitted it."""
    return hashlib.sha256(f"{owner}|{study_hash}".encode()).hexdigest()


def evaluations_planned(rs, n_tasks: int) -> int:
    """The most evaluations the study's tasks can ask for (vtvl.study.plan.evaluations_per_task x tasks)."""
    from vtvl.study.plan import evaluations_per_task
    return evaluations_per_task(rs.study) * n_tasks


def flight_seconds(rs) -> float:
    """Simulated seconds of one flight of the study (its scenario's duration, after base.duration_s)."""
    return float(rs.scenario.get("duration_s") or 0.0)


def check_cost(rs, n_tasks: int, cfg: ServiceConfig, queued_flight_s: float = 0.0,
               field: str = "base.duration_s") -> float:
    """The study's cost (planned flights x flight seconds), refused above the service's bounds; returns it.

    The planned flights are the planner's (vtvl.study.plan.task_budget): the optimizer's requests, the
    roughness estimate, the convergence gradient and the held-out validation flights (design and baseline
    on every validation seed), per task.

    `field` names where the flight's duration came from (base.duration_s or the scenario's)."""
    from vtvl.study.plan import evaluations_per_request, task_budget
    dur = flight_seconds(rs)
    b = task_budget(rs.study)
    if dur > cfg.max_flight_duration_s:
        raise SubmitError(field, f"a flight of {dur:g} s; this service flies at most {cfg.max_flight_duration_s:g} s")
    flights = evaluations_planned(rs, n_tasks)
    cost = flights * dur
    if cost > cfg.max_flight_seconds_per_study:
        raise SubmitError("optimizer.max_evaluations", (
            f"the study plans {flights} flights ({n_tasks} tasks x ({rs.study.optimizer.max_evaluations} requests x "
            f"{evaluations_per_request(rs.study)} flights a request + {b['noise']} roughness + {b['convergence']} "
            f"convergence + {b['validation']} held-out validation flights)) of {dur:g} s: "
            f"{cost:.4g} flight seconds; this service takes at most {cfg.max_flight_seconds_per_study:.4g} a study "
            "(fewer variables, seeds, tasks or requests, or shorter flights)"))
    if queued_flight_s + cost > cfg.max_flight_seconds_per_token:
        raise SubmitError("", f"{cost:.4g} flight seconds on top of the {queued_flight_s:.4g} this token has queued "
                              f"exceed its limit of {cfg.max_flight_seconds_per_token:.4g}; wait for a study or "
                              "cancel one")
    return cost


def prepare(doc: Any, cfg: ServiceConfig):
    """(resolved study, planned tasks) of a submitted document, or SubmitError / StudyFileError."""
    from vtvl.study.model import StudyFileError, load_study
    from vtvl.study.plan import plan_tasks
    if not isinstance(doc, dict):
        raise SubmitError("", f"a study is a JSON object, not {type(doc).__name__}")
    # cheap bounds first: a 'divisions' of 10^6 must not be planned at all
    ws = ((doc.get("pareto") or {}) if isinstance(doc.get("pareto"), dict) else {}).get("weighted_sum")
    n_obj = len(doc["objectives"]) if isinstance(doc.get("objectives"), list) else 1
    if isinstance(ws, dict) and isinstance(ws.get("divisions"), int) and not isinstance(ws["divisions"], bool) \
            and (ws["divisions"] + 1) ** max(1, n_obj) > 100 * cfg.max_tasks_per_study ** 2:
        raise SubmitError("pareto.weighted_sum.divisions", f"{ws['divisions']} divisions over {n_obj} objectives "
                                                            f"make too many tasks (at most {cfg.max_tasks_per_study})")
    check_document(doc)
    check_files(doc, cfg)
    check_inline_documents(doc)
    try:
        rs = load_study(doc, base_dir=cfg.study_dir)
    except StudyFileError as e:
        raise SubmitError(e.path, relative_paths(e.reason, cfg)) from None
    n_int = 1
    for v in rs.study.integers:
        n_int *= len(v.values or [])
    if n_int > cfg.max_tasks_per_study:
        raise SubmitError("variables", f"the integer variables make {n_int} combinations; this service takes at "
                                       f"most {cfg.max_tasks_per_study} tasks")
    try:
        tasks = plan_tasks(rs)  # refuses statistics the seeds cannot support, naming the field
    except StudyFileError as e:
        raise SubmitError(e.path, relative_paths(e.reason, cfg)) from None
    check_limits(rs, len(tasks), cfg)
    return rs, tasks
