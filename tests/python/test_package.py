"""The package's shape: where its data is read from, its type stubs, and no module importing the CLI.

The tests run against the editable install (make setup), which reads the data
from the checkout (vtvl.resources); the installed wheel is checked by
test_wheel_install.py (make test-full).
"""
from __future__ import annotations

import ast
import importlib.resources
import inspect
from pathlib import Path

import pytest

import vtvl
from vtvl import _core, resources

REPO = Path(__file__).resolve().parents[2]


def test_the_editable_install_reads_every_data_folder_from_the_checkout():
    assert resources.origin() == "checkout"
    assert resources.checkout() == resources.data_root() == resources.install_root() == REPO
    assert resources.json_schema_dir() == REPO / "schemas" / "json"
    assert resources.json_schema("study") == REPO / "schemas" / "json" / "study.schema.json"
    assert resources.migrations_dir() == REPO / "schemas" / "sql"
    assert resources.paper_dir() == REPO / "jobs" / "paper"
    assert resources.studies_dir() == REPO / "jobs" / "studies"
    assert resources.jobs_dir() == REPO / "jobs"
    # and no copy of it is installed beside the extension
    assert not importlib.resources.files("vtvl").joinpath(resources.PACKAGE_DATA).is_dir()


def test_every_reader_of_data_goes_through_resources():
    from vtvl import files, schemas
    from vtvl.service.config import ServiceConfig
    from vtvl.study import model, store
    assert schemas.SCHEMA_DIR == resources.json_schema_dir()
    assert model.SCHEMA_FILE == resources.json_schema("study") and model.SCHEMA_FILE.is_file()
    assert store.SQL_DIR == resources.migrations_dir()
    assert [p.name for _, p in store.migrations()] == sorted(p.name for p in (REPO / "schemas" / "sql").glob("*.sql"))
    assert files.default_path("vehicle") == REPO / "jobs" / "paper" / "vehicle.json"
    cfg = ServiceConfig()
    assert (Path(cfg.study_dir), Path(cfg.files_root)) == (REPO / "jobs" / "studies", REPO / "jobs")
    # no module of the package finds its data relative to its own file, except vtvl.resources (the
    # checkout) and vtvl.bench (make bench: a development tool running the checkout's bench/ and build/)
    for path in (REPO / "vtvl").rglob("*.py"):
        if path.relative_to(REPO).as_posix() in ("vtvl/resources.py", "vtvl/bench.py"):
            continue
        text = path.read_text()
        assert "__file__" not in text, f"{path.relative_to(REPO)} reads files relative to itself"


def test_the_layout_names_checkout_folders_that_hold_files():
    # CMake installs exactly these folders into the wheel (test_wheel_install.py compares the copies)
    for rel in resources.LAYOUT.values():
        assert any(p.is_file() for p in (REPO / rel).iterdir()), rel


def test_regress_takes_the_repository_explicitly(tmp_path):
    from vtvl.regress import JobError, repo_root
    assert repo_root() == REPO
    assert repo_root(REPO) == REPO
    with pytest.raises(JobError, match=f"--repo {tmp_path}: not a vtvl checkout"):
        repo_root(tmp_path)


def test_the_extension_has_generated_type_stubs_naming_its_classes():
    pkg = importlib.resources.files("vtvl")
    assert pkg.joinpath("py.typed").is_file()
    stub = Path(_core.__file__).with_name("_core.pyi")
    assert stub.is_file(), f"no stub beside {_core.__file__}"
    text = stub.read_text()
    classes = [n for n, v in vars(_core).items() if inspect.isclass(v) and not n.startswith("_")]
    assert classes
    for name in classes:
        assert f"class {name}" in text, name
    tree = ast.parse(text)  # a valid Python stub
    assert any(isinstance(n, ast.ClassDef) for n in tree.body)


def _imported_modules(path: Path) -> set[str]:
    """Every vtvl module a file imports, at module level or inside a function."""
    tree = ast.parse(path.read_text())
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out.add(node.module)
            out |= {f"{node.module}.{a.name}" for a in node.names}
    return {m for m in out if m == "vtvl" or m.startswith("vtvl.")}


def test_no_module_imports_the_cli():
    # vtvl.cli is the top of the package: it imports the subcommands, none imports it back
    for path in (REPO / "vtvl").rglob("*.py"):
        if path == REPO / "vtvl" / "cli.py":
            continue
        assert "vtvl.cli" not in _imported_modules(path), f"{path.relative_to(REPO)} imports vtvl.cli"
    assert vtvl.__name__ == "vtvl"


def test_no_tracked_file_holds_a_merge_conflict_marker():
    """A conflict resolved by hand once left its markers in the README's architecture section unseen."""
    import re
    import subprocess
    try:
        out = subprocess.run(["git", "ls-files", "-z"], cwd=REPO, capture_output=True, check=True).stdout
        files = [REPO / f for f in out.decode().split("\0") if f]
    except (OSError, subprocess.CalledProcessError):  # not a git checkout (an unpacked sdist): the text files
        files = [p for ext in ("md", "py", "cpp", "hpp", "h", "json", "toml", "txt", "js", "html", "css", "sql")
                 for p in REPO.rglob(f"*.{ext}") if ".venv" not in p.parts and "build" not in p.parts]
    marker = re.compile(rb"^(<{7} |>{7} |={7}$)", re.M)
    bad = []
    for f in files:
        if not f.is_file() or f.stat().st_size > 5_000_000:
            continue
        data = f.read_bytes()
        if b"\0" in data[:8192]:
            continue  # binary
        if marker.search(data):
            bad.append(str(f.relative_to(REPO)))
    assert len(files) > 100 and bad == [], bad
