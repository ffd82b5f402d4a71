"""/v1/studies: submit, list, read, its tasks, cancel, progress events (SSE), Pareto downloads, the HTML report."""
from __future__ import annotations

import asyncio
import io
import json
import logging
import time
from typing import Annotated, Any, Optional

from fastapi import APIRouter, Header, HTTPException, Path, Query, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import HTMLResponse, JSONResponse, Response, StreamingResponse
from starlette.concurrency import run_in_threadpool

from vtvl.service.auth import CurrentPrincipal, CurrentSubmitter, Principal
from vtvl.service.config import ServiceConfig
from vtvl.service.deps import ConfigDep, RelayDep, ReportsDep, StoreDep
from vtvl.service.models import (Cancelled, ParetoJson, ProgressSummary, State, StudyCreated, StudyDetail, StudyPage,
                                 StudySummary, TaskCounts, TaskList, TaskRow)
from vtvl.study.model import json_safe
from vtvl.study.store import TERMINAL_EVENTS, Store, public_state
from vtvl.study.views import running_tasks, time_left

router = APIRouter(prefix="/v1/studies", tags=["studies"])
log = logging.getLogger("vtvl.service")

MAX_ID = 2 ** 63 - 1
StudyId = Annotated[int, Path(ge=1, le=MAX_ID, description="the study's id")]
NOT_FOUND = {404: {"description": "no such study (or not this token's)"}}
AUTH = {401: {"description": "missing or unknown token"}}
TERMINAL = ("complete", "failed", "cancelled")
SSE_PAGE = 500  # stored events read per query of an event stream


def _study_row(store: Store, study_id: int, who: Principal) -> dict:
    try:
        row = store.study_row(study_id)
    except KeyError:
        raise HTTPException(status_code=404, detail=f"no study {study_id}") from None
    if not who.owns(row.get("owner")):
        raise HTTPException(status_code=404, detail=f"no study {study_id}")
    return row


def _summary(store: Store, row: dict, counts: dict) -> StudySummary:
    total = sum(counts.values())
    ended = counts["complete"] + counts["failed"]
    seconds_left = None
    if counts.get("running"):  # one index lookup per running task (vtvl.study.views)
        running, _ = running_tasks(store, store.task_states(row["study_id"]))
        seconds_left = time_left(running, counts)
    progress = ProgressSummary(tasks_total=total, tasks_ended=ended, fraction=ended / total if total else 1.0,
                               evaluations_stored=int(row.get("evaluations_stored") or 0),
                               evaluations_planned=row.get("evaluations_total"), seconds_left=seconds_left)
    return StudySummary(id=row["study_id"], name=row["name"], owner=row.get("owner"), state=public_state(row),
                        created_at=row["created_at"], updated_at=row["updated_at"], tasks=TaskCounts(**counts),
                        objectives=[o["metric"] for o in store.study_spec(row["study_id"])["objectives"]],
                        progress=progress)


def _links(sid: int) -> dict:
    base = f"/v1/studies/{sid}"
    return {"self": base, "events": f"{base}/events", "cancel": f"{base}/cancel", "csv": f"{base}/pareto.csv",
            "parquet": f"{base}/pareto.parquet", "json": f"{base}/pareto.json", "report": f"{base}/report"}


# ---------------------------------------------------------------------------------------------- submit, list

def study_body_schema() -> dict:
    """The study JSON Schema (schemas/json/study.schema.json) as the OpenAPI request body: its local
    ``$defs`` inlined (a ``$ref`` in OpenAPI resolves against the OpenAPI document, not the schema)."""
    from vtvl.study.model import SCHEMA_FILE
    schema = json.loads(SCHEMA_FILE.read_text())
    defs = schema.pop("$defs", {})
    for k in ("$schema", "$id"):
        schema.pop(k, None)

    def inline(node):
        if isinstance(node, dict):
            ref = node.get("$ref")
            if isinstance(ref, str) and ref.startswith("#/$defs/"):
                rest = {k: v for k, v in node.items() if k != "$ref"}
                return {**inline(defs[ref[len("#/$defs/"):]]), **inline(rest)}
            return {k: inline(v) for k, v in node.items()}
        if isinstance(node, list):
            return [inline(v) for v in node]
        return node
    return inline(schema)


@router.post("", status_code=201, response_model=StudyCreated,
             responses={200: {"model": StudyCreated, "description": "the same study was already submitted"},
                        **AUTH, 403: {"description": "read-only token"},
                        413: {"description": "body over the size limit"},
                        422: {"description": "not a valid study: detail[0].path names the field"},
                        429: {"description": "too many queued studies for this token"}},
             openapi_extra={"requestBody": {"required": True, "content": {"application/json": {
                 "schema": study_body_schema()}}}})
async def submit_study(request: Request, who: CurrentSubmitter, cfg: ConfigDep, store: StoreDep) -> Any:
    """Submit a study file as JSON. Validated; 422 names the field path; returns the id and a Location."""
    body = await request.body()
    return await run_in_threadpool(_submit, cfg, store, who, body)


def _submit(cfg: ServiceConfig, store: Store, who: Principal, body: bytes) -> JSONResponse:
    from vtvl.schemas import loads_document
    from vtvl._core import InputError
    from vtvl.service.submit import (MAX_DEPTH, SubmitError, check_cost, evaluations_planned, owner_hash, prepare,
                                     relative_paths)
    from vtvl.study.plan import code_version
    queued = store.count_queued(who.name)
    if queued >= cfg.max_queued_per_token:
        raise HTTPException(status_code=429, detail=f"{who.name!r} has {queued} studies queued or running (at most "
                                                    f"{cfg.max_queued_per_token}); wait for one or cancel one")
    try:
        doc = loads_document(body.decode("utf-8"))
    except (UnicodeDecodeError, ValueError) as e:
        return _invalid("", f"not valid JSON: {e}", "json_invalid")
    except RecursionError:
        return _invalid("", f"not valid JSON here: nested deeper than {MAX_DEPTH} levels", "json_invalid")
    try:
        rs, tasks = prepare(doc, cfg)
    except SubmitError as e:
        return _invalid(e.path, e.message)
    except RecursionError:
        return _invalid("", f"the document is nested too deeply (at most {MAX_DEPTH} levels)")
    except (InputError, ValueError, TypeError, KeyError, IndexError, OverflowError) as e:
        # the last line of defence: a shape no check above foresaw is still the client's 422, not a 500
        log.warning("submit: %s refused by a loader: %s: %s", who.name, type(e).__name__, e)
        return _invalid("", relative_paths(f"the study cannot be resolved: {e}", cfg))
    key = owner_hash(rs.hash, who.name)
    existing = store.find_study(key)
    planned = evaluations_planned(rs, len(tasks))
    if existing is None:
        try:
            field = "base.duration_s" if "duration_s" in doc["base"] else "base.scenario.duration_s"
            cost = check_cost(rs, len(tasks), cfg, store.flight_seconds_queued(who.name), field)
        except SubmitError as e:
            return _invalid(e.path, e.message, "cost_limit")
    sid = existing if existing is not None else store.create_study(
        rs.name, key, rs.resolved_doc, code_version(), tasks, owner=who.name, evaluations_total=planned,
        flight_seconds_planned=cost)
    row = store.study_row(sid)
    out = StudyCreated(id=sid, name=row["name"], state=public_state(row), tasks=len(tasks),
                       evaluations_planned=planned, existing=existing is not None, location=f"/v1/studies/{sid}")
    return JSONResponse(out.model_dump(), status_code=200 if existing is not None else 201,
                        headers={"Location": f"/v1/studies/{sid}"})


def _invalid(path: str, msg: str, kind: str = "study_invalid") -> JSONResponse:
    from vtvl.study.model import parse_path
    loc: list = ["body"]
    if path:
        try:
            head, rest = parse_path(path)
            loc += [head, *rest]
        except Exception:  # noqa: BLE001 - an odd path is still reported as text
            loc.append(path)
    return JSONResponse(status_code=422, content={"detail": [
        {"loc": loc, "path": path, "msg": msg, "type": kind}]})


@router.get("", response_model=StudyPage, responses=AUTH)
def list_studies(store: StoreDep, cfg: ConfigDep, who: CurrentPrincipal,
                 state: Annotated[Optional[State], Query(description="only studies in this state")] = None,
                 limit: Annotated[int, Query(ge=1, le=1000)] = 50,
                 offset: Annotated[int, Query(ge=0, le=2 ** 62)] = 0) -> StudyPage:
    """The token's studies, newest first, filtered by state, paginated (limit, offset)."""
    limit = min(limit, cfg.page_size_max)
    rows, total = store.query_studies(None if who.sees_all else who.name, state, limit, offset)
    items = [_summary(store, r, {k: r[k] for k in ("pending", "running", "complete", "failed")}) for r in rows]
    nxt = None
    if offset + limit < total:
        nxt = f"/v1/studies?limit={limit}&offset={offset + limit}" + (f"&state={state}" if state else "")
    return StudyPage(items=items, total=total, limit=limit, offset=offset, next=nxt)


# ---------------------------------------------------------------------------------------------- one study

@router.get("/{study_id}", response_model=StudyDetail, responses={**AUTH, **NOT_FOUND})
async def get_study(store: StoreDep, study_id: StudyId, who: CurrentPrincipal) -> Response:
    """State, progress (stored: it survives restarts), best point per objective, Pareto summary."""
    # On the event loop, no thread hop: the read is a few indexed queries whatever the study's size
    # (vtvl.study.views), and a WAL reader never waits for a writer.
    from vtvl.study.views import study_view
    view = json_safe(study_view(store, _study_row(store, study_id, who)))
    return Response(StudyDetail(**view, links=_links(study_id)).model_dump_json(), media_type="application/json")


@router.get("/{study_id}/tasks", response_model=TaskList, responses={**AUTH, **NOT_FOUND})
def study_tasks(store: StoreDep, study_id: StudyId, who: CurrentPrincipal) -> Response:
    """Every task of the study: state, attempts, optimizer requests, result code, convergence, error (a
    running task's requests and best objective from its newest iteration event)."""
    _study_row(store, study_id, who)
    items = []
    for t in store.tasks(study_id):
        r = t.get("result") or {}
        opt = r.get("optimizer") or {}
        row = {"task_id": t["task_id"], "task_key": t["task_key"], "state": t["state"], "attempts": t["attempts"],
               "lease_owner": t["lease_owner"], "requests": opt.get("requests"), "evaluations": r.get("evaluations"),
               "objective": r.get("objective"), "feasible": r.get("feasible"),
               "result": None if opt.get("result") is None else str(opt.get("result")),
               "convergence": r.get("convergence"), "error": t.get("error"), "started_at": t.get("started_at"),
               "finished_at": t.get("finished_at")}
        if t["state"] == "running":
            ev = store.newest_task_event(t["task_id"], ("iteration", "progress"))
            d = ev["data"] if ev else {}
            row.update(requests=d.get("iteration"), evaluations=d.get("evaluations_done"),
                       objective=d.get("best_objective"))
        items.append(TaskRow(**json_safe(row)))
    return Response(TaskList(study_id=study_id, items=items).model_dump_json(), media_type="application/json")


@router.post("/{study_id}/cancel", response_model=Cancelled,
             responses={**AUTH, **NOT_FOUND, 403: {"description": "read-only token"},
                        409: {"description": "the study has already finished"}})
def cancel_study(store: StoreDep, relay: RelayDep, study_id: StudyId, who: CurrentSubmitter) -> Cancelled:
    """Cancel a study: its pending tasks end now, running ones at their worker's next check."""
    _study_row(store, study_id, who)
    final = store.cancel_study(study_id)
    if final is not None:
        raise HTTPException(status_code=409, detail=f"study {study_id} has already finished ({final})")
    evs = store.events(study_id, 0, limit=1, kinds=("study_cancelled",), newest=True)
    if evs:
        relay.notify(evs[0])
    return Cancelled(id=study_id, state="cancelled", tasks=TaskCounts(**store.task_counts(study_id)))


# ---------------------------------------------------------------------------------------------- events (SSE)

def _sse(ev: dict, extra: Optional[dict] = None) -> bytes:
    data = dict(ev["data"])
    if extra:
        data.update(extra)
    text = json.dumps(json_safe(data), allow_nan=False, sort_keys=True)  # non-finite as null, as every response
    return f"id: {ev['event_id']}\nevent: {ev['kind']}\ndata: {text}\n\n".encode()


@router.get("/{study_id}/events", responses={
    **AUTH, **NOT_FOUND, 200: {"content": {"text/event-stream": {}},
                               "description": "Server-Sent Events: id = stored event id, event = kind, data = JSON"}})
async def study_events(store: StoreDep, cfg: ConfigDep, relay: RelayDep, study_id: StudyId, who: CurrentPrincipal,
                       last_event_id: Annotated[Optional[str], Header(
                           alias="Last-Event-ID", pattern=r"^(\s*|null|\d{1,19})$",
                           description="the last event id seen (EventSource sends it on reconnect); empty or "
                                       "'null': none")] = None,
                       after: Annotated[Optional[int], Query(ge=0, le=MAX_ID,
                                                             description="like Last-Event-ID")] = None,
                       follow: Annotated[bool, Query(description="false: send what is stored and end")] = True
                       ) -> StreamingResponse:
    """The study's progress as Server-Sent Events, live (relayed from LCM) and from the store.

    Resumes after ``Last-Event-ID`` (or ``?after=``); ends after the study's terminal event
    (``study_done`` or ``study_cancelled``)."""
    await run_in_threadpool(_study_row, store, study_id, who)
    seen = int(last_event_id) if last_event_id and last_event_id.strip().isdigit() else 0
    if seen > MAX_ID:
        raise RequestValidationError([{"loc": ("header", "Last-Event-ID"), "msg": f"at most {MAX_ID}",
                                       "type": "less_than_equal", "input": last_event_id}])
    start = max(seen, after or 0)

    async def stored(after: int, before: Optional[int] = None):
        """The stored events after `after` (and before `before`), page by page, until none is left."""
        while True:
            evs = await run_in_threadpool(store.events, study_id, after, SSE_PAGE)
            for ev in evs:
                if before is not None and ev["event_id"] >= before:
                    return
                yield ev
                after = ev["event_id"]
            if len(evs) < SSE_PAGE:
                return

    async def stream():
        last = start
        q = relay.subscribe(study_id)
        try:
            yield b"retry: 1000\n\n"
            keepalive_at = time.monotonic() + cfg.sse_keepalive_s
            end_at = time.monotonic() + cfg.sse_max_stream_s
            while time.monotonic() < end_at:
                row = await run_in_threadpool(store.study_row, study_id)
                finished = public_state(row) in TERMINAL
                async for ev in stored(last):  # catch up from the store
                    yield _sse(ev)
                    last = ev["event_id"]
                    if ev["kind"] in TERMINAL_EVENTS:
                        return
                if finished or not follow:
                    return
                try:
                    ev = await asyncio.wait_for(q.get(), timeout=cfg.sse_poll_s)
                except asyncio.TimeoutError:
                    if time.monotonic() > keepalive_at:
                        keepalive_at = time.monotonic() + cfg.sse_keepalive_s
                        yield b": keepalive\n\n"
                    continue
                if ev["event_id"] <= last:
                    continue
                # what the multicast lost, a full relay queue dropped or came before: in order, every page
                async for g in stored(last, before=ev["event_id"]):
                    yield _sse(g)
                    last = g["event_id"]
                    if g["kind"] in TERMINAL_EVENTS:
                        return
                extra = {"published_utime": ev.get("utime"), "relayed_utime": ev.get("received_utime")} \
                    if "utime" in ev else None
                yield _sse(ev, extra)
                last = ev["event_id"]
                if ev["kind"] in TERMINAL_EVENTS:
                    return
        finally:
            relay.unsubscribe(study_id, q)

    return StreamingResponse(stream(), media_type="text/event-stream",
                             headers={"Cache-Control": "no-cache", "X-Accel-Buffering": "no"})


# ---------------------------------------------------------------------------------------------- results

AllPoints = Annotated[bool, Query(description="every task's point, dominated and infeasible too")]


@router.get("/{study_id}/pareto.csv", response_class=Response,
            responses={**AUTH, **NOT_FOUND, 200: {"content": {"text/csv": {}}}})
def pareto_csv(store: StoreDep, study_id: StudyId, who: CurrentPrincipal, all: AllPoints = False) -> Response:
    """The non-dominated points (design, objectives, reported quantities) as CSV, one row a point."""
    from vtvl.study.tables import pareto_frame
    _study_row(store, study_id, who)
    df = pareto_frame(store, study_id, all_points=all)
    return Response(df.to_csv(index=False), media_type="text/csv",
                    headers={"Content-Disposition": f'attachment; filename="study-{study_id}-pareto.csv"'})


@router.get("/{study_id}/pareto.parquet", response_class=Response,
            responses={**AUTH, **NOT_FOUND, 200: {"content": {"application/vnd.apache.parquet": {}}}})
def pareto_parquet(store: StoreDep, study_id: StudyId, who: CurrentPrincipal, all: AllPoints = False) -> Response:
    """The same table as Parquet."""
    from vtvl.study.tables import pareto_frame
    _study_row(store, study_id, who)
    buf = io.BytesIO()
    pareto_frame(store, study_id, all_points=all).to_parquet(buf, index=False)
    return Response(buf.getvalue(), media_type="application/vnd.apache.parquet",
                    headers={"Content-Disposition": f'attachment; filename="study-{study_id}-pareto.parquet"'})


@router.get("/{study_id}/pareto.json", response_model=ParetoJson, responses={**AUTH, **NOT_FOUND})
def pareto_json(store: StoreDep, study_id: StudyId, who: CurrentPrincipal, all: AllPoints = False) -> ParetoJson:
    """The points with everything the store holds (non-finite numbers as null, like every response)."""
    from vtvl.study.convergence import verdict
    from vtvl.study.tables import heldout_columns
    _study_row(store, study_id, who)
    pts = store.pareto_points(study_id, non_dominated_only=not all)
    names = [o["metric"] for o in store.study_spec(study_id)["objectives"]]
    tasks = []
    for t in store.tasks(study_id):
        conv = (t.get("result") or {}).get("convergence") if t["state"] == "complete" else None
        tasks.append({"task_id": t["task_id"], "task_key": t["task_key"], "state": t["state"],
                      "converged": None if conv is None else bool(conv.get("converged")), "convergence": conv,
                      "verdict": verdict(conv) if t["state"] == "complete" else t["state"]})
    ev = None
    front = pts if not all else store.pareto_points(study_id)
    if front:
        from vtvl.study.export import select_point
        from vtvl.study.heldout import export_verdict
        v = export_verdict(front, select_point(store, study_id)["task_id"])
        ev = {k: v[k] for k in ("export", "reason", "better", "worse", "alpha")}
    return ParetoJson.model_validate(json_safe({
        "study_id": study_id, "objectives": names,
        "points": [{**{k: p[k] for k in ("task_id", "design", "objectives", "constraints", "reported", "feasible",
                                         "dominated", "heldout", "convergence")},
                    "heldout_columns": heldout_columns(p, names)} for p in pts],
        "tasks": tasks, "export_verdict": ev}))


@router.get("/{study_id}/report", response_class=HTMLResponse, responses={**AUTH, **NOT_FOUND})
def report(store: StoreDep, cfg: ConfigDep, cache: ReportsDep, study_id: StudyId,
           who: CurrentPrincipal) -> HTMLResponse:
    """A self-contained HTML report: Pareto front in pairs of objectives, convergence, chosen designs'
    parameters, trajectory figures of the best point per objective (inline PNGs)."""
    from vtvl.study.report import build_report
    row = _study_row(store, study_id, who)
    key = (study_id, row["updated_at"], store.last_event_id(study_id))
    html = cache.get(key)
    if html is None:
        html = build_report(store, study_id, trajectories=cfg.report_trajectories)
        if public_state(row) in TERMINAL:
            cache.put(key, html)
    return HTMLResponse(html)

