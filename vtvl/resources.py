"""Where the package's data files are: JSON Schemas, SQL migrations, the paper's files, example studies.

The data lives in the repository's ``schemas/`` and ``jobs/`` (DESIGN.md's
layout). A wheel ships a copy inside the package, under ``vtvl/_data/`` with
the same relative layout (``_data/schemas/json``, ``_data/schemas/sql``,
``_data/jobs/paper``, ``_data/jobs/studies``, ``_data/jobs/tuned``; CMake installs them, see
core/python/CMakeLists.txt), found through :mod:`importlib.resources`.

An editable install (``make setup``) installs no copy: the package runs from
a checkout, and the data is read from the checkout itself, so an edit to
``jobs/paper/`` or a new migration takes effect without a reinstall. Which of
the two applies is decided once, by :func:`origin`: the package's own
``_data`` when it has one, else the checkout the package is imported from
(:func:`checkout`), else :class:`PackageDataError`.

Every function returns a :class:`pathlib.Path`: the data must be on the file
system (a wheel installed by pip is; a zip import is refused with a clear
error), because callers resolve relative paths against these directories
(a study's ``../paper/vehicle.json``, a scenario's controller files).
"""
from __future__ import annotations

import functools
import importlib.resources
import re
from pathlib import Path

#: the data directories, relative to the data root (the checkout, or the package's ``_data``)
LAYOUT = {
    "json_schemas": "schemas/json",
    "migrations": "schemas/sql",
    "paper": "jobs/paper",
    "studies": "jobs/studies",
    "tuned": "jobs/tuned",  # the design studies' exports, which scenarios III, IV, III-ft and IV-ft fly
}

PACKAGE_DATA = "_data"  # the data root's name inside an installed package


class PackageDataError(FileNotFoundError):
    """The package's data files are neither installed with it nor in a checkout it runs from."""


def _package_dir() -> Path:
    """The directory this module was imported from (in an editable install: the checkout's ``vtvl/``)."""
    return Path(__file__).resolve().parent


def checkout() -> Path | None:
    """The repository checkout the package is imported from, or None (an installed wheel).

    A checkout is the directory above the package that holds a ``pyproject.toml``
    declaring the project ``vtvl`` and every directory of :data:`LAYOUT`.
    """
    root = _package_dir().parent
    pyproject = root / "pyproject.toml"
    try:
        text = pyproject.read_text()
    except OSError:
        return None
    if not re.search(r'(?m)^name\s*=\s*"vtvl"\s*$', text):
        return None
    if not all((root / rel).is_dir() for rel in LAYOUT.values()):
        return None
    return root


@functools.lru_cache(maxsize=None)
def _root() -> tuple[str, Path]:
    shipped = importlib.resources.files("vtvl").joinpath(PACKAGE_DATA)
    if shipped.is_dir():
        if not isinstance(shipped, Path):
            raise PackageDataError(f"vtvl: the package data {shipped!r} is not on the file system "
                                   f"(a zip import?); install the wheel with pip")
        return "package", shipped
    root = checkout()
    if root is not None:
        return "checkout", root
    raise PackageDataError(f"vtvl: the package data is missing: no {PACKAGE_DATA}/ in the package "
                           f"({_package_dir()}) and the package does not run from a checkout; "
                           f"reinstall the vtvl wheel")


def origin() -> str:
    """``"package"`` (the wheel's ``vtvl/_data``) or ``"checkout"`` (an editable install's repository)."""
    return _root()[0]


def data_root() -> Path:
    """The directory the :data:`LAYOUT` paths are relative to: ``vtvl/_data`` or the checkout."""
    return _root()[1]


def install_root() -> Path:
    """Everything this installation reads lives under here: the checkout, or the installed package directory.

    The service replaces it with ``<server>`` in messages it returns.
    """
    kind, root = _root()
    return root.parent if kind == "package" else root


def _dir(kind: str) -> Path:
    path = data_root() / LAYOUT[kind]
    if not path.is_dir():
        raise PackageDataError(f"vtvl: {LAYOUT[kind]}/ is missing from the package data at {data_root()}; "
                               f"reinstall the vtvl wheel")
    return path


def json_schema_dir() -> Path:
    """The JSON Schemas (``schemas/json``): one ``<kind>.schema.json`` per input kind."""
    return _dir("json_schemas")


def json_schema(kind: str) -> Path:
    """The JSON Schema file of a kind (``vehicle``, ``controller``, ``scenario``, ``study``, ...)."""
    return json_schema_dir() / f"{kind}.schema.json"


def migrations_dir() -> Path:
    """The store's SQL migrations (``schemas/sql``): ``NNN_name.sql``, applied in order."""
    return _dir("migrations")


def paper_dir() -> Path:
    """The paper's default files (``jobs/paper``): vehicle, controller, scenario and results JSON."""
    return _dir("paper")


def studies_dir() -> Path:
    """The shipped design studies (``jobs/studies``); their base files are ``../paper/*.json``."""
    return _dir("studies")


def jobs_dir() -> Path:
    """The folder holding :func:`paper_dir` and :func:`studies_dir` (``jobs``): the service's default files root."""
    return paper_dir().parent


def program(name: str) -> Path:
    """A program built with the package (``vtvl_fsw_lcm``, software in the loop): ``$VTVL_<NAME>``, the wheel's
    ``vtvl/bin/``, else a checkout's build folders (``build/py`` of ``make setup``, ``build/core`` of CMake).
    FileNotFoundError naming where it looked and how to build it."""
    import os
    env_key = "VTVL_" + name.upper().removeprefix("VTVL_")
    candidates = [Path(os.environ[env_key])] if os.environ.get(env_key) else []
    shipped = importlib.resources.files("vtvl").joinpath("bin", name)
    if isinstance(shipped, Path):
        candidates.append(shipped)
    root = checkout()
    if root is not None:
        candidates += [root / "build" / "py" / name, root / "build" / "core" / name]
    for c in candidates:
        if c.is_file() and os.access(c, os.X_OK):
            return c
    raise FileNotFoundError(f"{name} not found (looked at {', '.join(map(str, candidates))}): build it with "
                            f"`make setup` or `cmake --build build/core --target {name}`, or set {env_key}")
