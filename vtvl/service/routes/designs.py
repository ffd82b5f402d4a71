"""/v1/studies/{id}/designs: every evaluated design in one payload, a design's flight (a job a worker
flies, its result cached in the store) and a design's vehicle and controller files."""
from __future__ import annotations

import asyncio
import json
import time
from typing import Annotated, Literal, Optional

from fastapi import APIRouter, Header, HTTPException, Path, Query
from fastapi.responses import Response
from starlette.concurrency import run_in_threadpool

from vtvl.service.auth import CurrentPrincipal, Principal
from vtvl.service.deps import ConfigDep, DesignsDep, StoreDep
from vtvl.service.models import DesignFiles, Designs, FlightJob
from vtvl.study.model import json_safe
from vtvl.service.routes.studies import AUTH, NOT_FOUND, StudyId, _study_row
from vtvl.study.store import Store

router = APIRouter(prefix="/v1/studies", tags=["designs"])

DesignKey = Annotated[str, Path(pattern=r"^[0-9a-f]{16}$", description="a design's key (GET /designs: columns.key)")]
NO_DESIGN = {404: {"description": "no such study (or not this token's), or no such design in it"}}
WAIT_POLL_S = 0.1  # a waiting flight request reads its job's state this often


def _payload(store: Store, cache, study_id: int, who: Principal) -> tuple[bytes, dict, str]:
    """(JSON body, payload, version) of the study's design map, from the cache while the study is unchanged."""
    from vtvl.service.designs import designs_payload
    row = _study_row(store, study_id, who)
    version = cache.version(row)
    hit = cache.get(study_id, version)
    if hit is not None:
        return hit[0], hit[1], version
    payload = designs_payload(store, study_id)
    body = Designs.model_validate(payload).model_dump_json().encode()
    cache.put(study_id, version, body, payload)
    return body, payload, version


def _design(store: Store, cache, study_id: int, key: str, who: Principal) -> dict:
    _, payload, _ = _payload(store, cache, study_id, who)
    cols = payload["columns"]
    try:
        i = cols["key"].index(key)
    except ValueError:
        raise HTTPException(status_code=404, detail=f"study {study_id} has no evaluated design {key}") from None
    return {v: cols["design"][v][i] for v in payload["variables"]}


@router.get("/{study_id}/designs", response_model=Designs,
            responses={**AUTH, **NOT_FOUND, 304: {"description": "unchanged since the ETag sent (If-None-Match)"}})
def designs(store: StoreDep, cache: DesignsDep, study_id: StudyId, who: CurrentPrincipal,
            if_none_match: Annotated[Optional[str], Header(alias="If-None-Match", max_length=200)] = None
            ) -> Response:
    """Every design evaluated on all of the study's seeds, in columns (one payload whatever the study's
    size): variables, Monte Carlo objectives, feasibility, dominance in the map, per-seed status and metrics;
    the task optima's held-out figures and convergence. ETag: the study's version."""
    body, _, version = _payload(store, cache, study_id, who)
    etag = f'"{version}"'
    if if_none_match is not None and etag in [t.strip() for t in if_none_match.split(",")]:
        return Response(status_code=304, headers={"ETag": etag})
    return Response(body, media_type="application/json", headers={"ETag": etag, "Cache-Control": "no-cache"})


@router.post("/{study_id}/designs/{key}/flight", response_model=FlightJob,
             responses={**AUTH, **NO_DESIGN, 202: {"model": FlightJob, "description": "queued or flying: ask again "
                                                                                      "(the same job)"},
                        409: {"description": "the study's evaluator is analytic: its designs are not flown"},
                        422: {"description": "not a seed of the study"},
                        429: {"description": "the study has as many flights as the service allows"}})
async def design_flight(store: StoreDep, cfg: ConfigDep, cache: DesignsDep, study_id: StudyId, key: DesignKey,
                        who: CurrentPrincipal,
                        seed: Annotated[Optional[int], Query(ge=0, le=2 ** 63 - 1, description=(
                            "one of the study's Monte Carlo seeds (default: the first)"))] = None,
                        wait_s: Annotated[float, Query(ge=0, le=30, description=(
                            "wait up to this long for the flight to end before answering 202"))] = 0.0
                        ) -> Response:
    """One closed-loop flight of an evaluated design on one of the study's seeds, as the study's evaluator
    flew it: the trajectory the report draws (positions and references in ENU, velocities, body rates,
    gimbal angles, thrust) and the flight's metrics. A worker flies it (the request queues a job); the
    result stays in the store, so asking again returns it at once. 200 with the result when it has ended,
    else 202 with the job (ask again, with ``wait_s`` to wait for it)."""
    job = await run_in_threadpool(_flight_job, store, cfg, cache, study_id, key, who, seed)
    end = time.monotonic() + wait_s
    while job["state"] in ("pending", "running") and time.monotonic() < end:
        await asyncio.sleep(WAIT_POLL_S)
        if store.flight_state(job["job_id"]) not in ("pending", "running"):
            job = await run_in_threadpool(store.flight_job, job["job_id"])
    out = FlightJob(job_id=job["job_id"], study_id=study_id, design_key=key, seed=job["seed"], state=job["state"],
                    error=job.get("error"), result=json_safe(job.get("result")))
    return Response(out.model_dump_json(), media_type="application/json",
                    status_code=202 if job["state"] in ("pending", "running") else 200)


def _flight_job(store: Store, cfg, cache, study_id: int, key: str, who: Principal, seed: Optional[int]) -> dict:
    from vtvl.study.model import DEFAULT_EVALUATOR
    design = _design(store, cache, study_id, key, who)
    spec = store.study_spec(study_id)
    if spec.get("evaluator", DEFAULT_EVALUATOR) != DEFAULT_EVALUATOR:
        raise HTTPException(status_code=409, detail=f"study {study_id} uses the analytic evaluator "
                                                    f"{spec.get('evaluator')}: its designs are not flown")
    seeds = [int(s) for s in spec.get("seeds", [])]
    seed = seeds[0] if seed is None else int(seed)
    if seed not in seeds:
        raise _invalid_seed(seed, seeds)
    job, _ = store.request_flight(study_id, key, seed, design, requested_by=who.name,
                                  max_jobs=cfg.max_flights_per_study)
    if job is None:
        raise HTTPException(status_code=429, detail=f"study {study_id} has {cfg.max_flights_per_study} flights on "
                                                    "demand, as many as this service allows")
    return job


def _invalid_seed(seed: int, seeds: list[int]) -> HTTPException:
    from fastapi.exceptions import RequestValidationError
    return RequestValidationError([{"loc": ("query", "seed"), "msg": f"seed {seed} is not one of the study's seeds "
                                    f"({', '.join(map(str, seeds))})", "type": "value_error", "input": seed}])


@router.get("/{study_id}/designs/{key}/files", response_model=DesignFiles,
            responses={**AUTH, **NO_DESIGN, 200: {"content": {"application/json": {}}}})
def design_files(store: StoreDep, cache: DesignsDep, study_id: StudyId, key: DesignKey, who: CurrentPrincipal,
                 part: Annotated[Optional[Literal["vehicle", "controller"]], Query(
                     description="one file alone, as a download (default: both, with the design)")] = None
                 ) -> Response:
    """The design's vehicle and controller files: the study's base files with the design's values set
    (what its flights flew)."""
    from vtvl.study.model import load_study
    design = _design(store, cache, study_id, key, who)
    docs = load_study(store.study_spec(study_id)).design_documents(design)
    if part is not None:
        return Response(json.dumps(docs[part], indent=2, sort_keys=True) + "\n", media_type="application/json",
                        headers={"Content-Disposition": f'attachment; filename="study-{study_id}-{key}-{part}.json"'})
    out = DesignFiles(study_id=study_id, design_key=key, design=design, vehicle=docs["vehicle"],
                      controller=docs["controller"])
    return Response(out.model_dump_json(), media_type="application/json")
