#!/usr/bin/env python3
"""Write a study's training design map with the held-out values of its task optima as a PNG.

    .venv/bin/python tools/study_figure.py --db STORE --study ID [--x METRIC --y METRIC] [--title T] -o OUT.png

The figure of the study report's design-map section (vtvl.study.report.heldout_map_figure) on its own:
every design the optimizers evaluated on the training seeds (light, coloured by the study's first
integer variable), each task optimum on the training seeds (filled) joined to its mean on the held-out
validation seeds (open, 95 % interval bars), and the baseline design on the held-out seeds (star). The
README's headline figure is made with it from the co-design study's store.
"""
from __future__ import annotations

import argparse
import sys


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--db", required=True, help="the study's SQLite store")
    p.add_argument("--study", type=int, required=True, help="study id in the store")
    p.add_argument("--x", default=None, help="objective on x (default: the study's first)")
    p.add_argument("--y", default=None, help="objective on y (default: the study's second)")
    p.add_argument("--title", default=None)
    p.add_argument("-o", "--out", required=True, help="PNG to write")
    p.add_argument("--dpi", type=int, default=110)
    a = p.parse_args(argv)
    from pathlib import Path
    from vtvl.study.design_map import design_map
    from vtvl.study.report import heldout_map_figure
    from vtvl.study.store import Store
    if not Path(a.db).exists():
        print(f"{a.db}: no such store", file=sys.stderr)
        return 2
    store = Store(a.db)
    try:
        row = store.get_study(a.study)
    except Exception as e:  # noqa: BLE001 - the store's message names the study
        print(f"{a.db}: {e}", file=sys.stderr)
        return 2
    spec = row["spec"]
    names = [o["metric"] for o in spec["objectives"]]
    x, y = a.x or names[0], a.y or names[1]
    for m, what in ((x, "--x"), (y, "--y")):
        if m not in names:
            print(f"{what}: {m!r} is not an objective of study {a.study} ({', '.join(names)})", file=sys.stderr)
            return 2
    ints = [v["name"] for v in spec.get("variables", []) if v.get("type") == "integer"]
    fig = heldout_map_figure(names, design_map(store, a.study), store.pareto_points(a.study),
                             ints[0] if ints else None, x, y, a.title)
    tmp = Path(a.out).with_suffix(".tmp.png")
    fig.savefig(tmp, dpi=a.dpi)
    tmp.replace(a.out)
    print(a.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
