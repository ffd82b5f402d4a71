"""Typed dependencies of the routes: the store, the configuration, the relay, the report and design caches.

The app factory (:func:`vtvl.service.main.create_app`) puts one of each on
``app.state``; this is the only module that reads it. Routes take them as
``Annotated`` aliases (``store: StoreDep``), so a route names what it uses
and a test can override any of them (``app.dependency_overrides``). They are
``async``: FastAPI runs a plain ``def`` dependency on the thread pool, a hop
per dependency per request for what is an attribute read.
"""
from __future__ import annotations

from typing import Annotated

from fastapi import Depends, Request

from vtvl.service.config import ServiceConfig
from vtvl.service.relay import Relay
from vtvl.study.store import Store


async def get_config(request: Request) -> ServiceConfig:
    return request.app.state.config


async def get_store(request: Request) -> Store:
    return request.app.state.store


async def get_relay(request: Request) -> Relay:
    return request.app.state.relay


async def get_reports(request: Request):
    return request.app.state.reports


async def get_designs(request: Request):
    return request.app.state.designs


ConfigDep = Annotated[ServiceConfig, Depends(get_config)]
StoreDep = Annotated[Store, Depends(get_store)]
RelayDep = Annotated[Relay, Depends(get_relay)]
ReportsDep = Annotated[object, Depends(get_reports)]
DesignsDep = Annotated[object, Depends(get_designs)]
