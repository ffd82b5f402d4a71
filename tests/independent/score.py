"""Score the project's validation workflow on the independent logs, by measured-data.md's definition of right.

Runs `vtvl discrepancy` (the CLI only, no project import) on each case's log, reads its report.json, and judges it:
hidden effects -> verdict `explained`, exactly the hidden effects named, every scored parameter within the
contract's tolerance, gap_after <= gap_before / 2; clean -> `no significant discrepancy`, no effect; out of the
library -> `unexplained` (effects reported beside that verdict are listed in the note, not counted as a cause).

    python tests/independent/score.py LOGDIR [--generate] [--cases A,B] [--threshold 0.95] [--vtvl PATH]

Prints a table and the overall score; exits 1 when the score is below the threshold.
"""
import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import cases as cs  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
CLEAN, EXPLAINED, UNEXPLAINED = cs.CLEAN, cs.EXPLAINED, cs.UNEXPLAINED
# the workflow's CLI command: issue 16 calls it `vtvl validate`; this checkout has `vtvl discrepancy LOG --out DIR`
SUBCOMMAND = "discrepancy"


def _rel(tol):
    """Each listed parameter within tol of its own true value."""
    def check(true, est, names):
        return [(n, abs(est[n] - true[n]) <= tol * abs(true[n])) for n in names]
    return check


def _of_largest(tol, idx=None):
    """Each component (of idx) within tol times the largest true component (of idx)."""
    def check(true, est, names):
        out = []
        for n in names:
            t, e = true[n], est[n]
            ii = idx if idx is not None else range(len(t))
            scale = max(abs(t[i]) for i in ii)
            out += [(f"{n}[{i}]", abs(e[i] - t[i]) <= tol * scale) for i in ii]
        return out
    return check


def _scale_check(true, est, names):
    return [(n, abs(est[n] - true[n]) <= 0.2 * abs(1.0 - true[n])) for n in names]


# measured-data.md, "Which log shows which effect, and how a fit is judged"
TOLERANCE = {
    "gimbal_backlash": (["half_width_rad"], _of_largest(0.2)),
    "mount_compliance": (["natural_freq_hz", "damping_ratio"], _rel(0.2)),
    "gimbal_rate_limit": (["rate_rad_s"], _rel(0.2)),
    "servo_dynamics": (["natural_freq_hz", "damping_ratio"], _rel(0.2)),
    "throttle_delay": (["delay_s"], _rel(0.2)),
    "throttle_dynamics": (["kc", "ke"], _rel(0.2)),
    "thrust_scale": (["scale"], _scale_check),
    "aero_drag": (["cda_body_m2"], _of_largest(0.2, idx=(1, 2))),
    "cg_offset": (["offset_m"], _of_largest(0.2, idx=(1, 2))),
    "gyro_bias": (["bias_rad_s"], _of_largest(0.2)),
    "ground_effect": (["gain", "height_scale_m"], _rel(0.3)),
    "thrust_misalignment": (["angle_rad"], _of_largest(0.2)),
    "servo_reaction_torque": (["inertia_scale"], _rel(0.2)),
}


def judge(case, report):
    """(right, note) of one report against its case."""
    verdict = report.get("verdict")
    named = [e["name"] for e in report.get("effects", [])]
    if case["expected"] == CLEAN:
        ok = verdict == CLEAN and not named
        return ok, "" if ok else f"named {named}"
    if case["expected"] == UNEXPLAINED:
        ok = verdict == UNEXPLAINED
        return ok, f"beside: {named}" if named else ""
    hidden = set(case["effects"])
    notes = []
    if set(named) != hidden or len(named) != len(hidden):
        notes.append(f"named {named}")
    params_ok = True
    for e in report.get("effects", []):
        if e["name"] not in hidden:
            continue
        names, check = TOLERANCE[e["name"]]
        try:
            res = check(case["effects"][e["name"]], e["parameters"], names)
        except (KeyError, TypeError, IndexError) as err:
            res = [(f"{e['name']}: missing {err}", False)]
        bad = [n for n, good in res if not good]
        if bad:
            params_ok = False
            notes.append(f"{e['name']} off: " + ", ".join(
                f"{n}={e['parameters'].get(n.split('[')[0])}" for n in bad) +
                f" (true {case['effects'][e['name']]})")
    gb, ga = report.get("gap_before", {}).get("value"), report.get("gap_after", {}).get("value")
    gap_ok = gb is not None and ga is not None and ga <= 0.5 * gb
    if not gap_ok:
        notes.append(f"gap {gb} -> {ga}")
    ok = verdict == EXPLAINED and not notes and params_ok
    return ok, "; ".join(notes)


def run_validate(vtvl, log_csv, out_dir):
    out_dir.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    proc = subprocess.run([str(vtvl), SUBCOMMAND, str(log_csv), "--out", str(out_dir)], capture_output=True,
                          text=True)
    dt = time.perf_counter() - t0
    rep = out_dir / "report.json"
    if proc.returncode != 0 or not rep.exists():
        return None, dt, (proc.stderr or proc.stdout).strip().splitlines()[-1:] or [f"exit {proc.returncode}"]
    return json.loads(rep.read_text()), dt, []


def score(log_dir, names=None, vtvl=None, generate=False, out=sys.stdout):
    """Run and judge the named cases (all if None); returns (fraction right, rows)."""
    log_dir = Path(log_dir)
    vtvl = Path(vtvl or REPO / ".venv" / "bin" / "vtvl")
    chosen = [cs.BY_NAME[n] for n in names] if names else cs.CASES
    rows = []
    gen_failed = {}
    if generate:
        import gen
        for c in chosen:
            if not (log_dir / f"{c['name']}.csv").exists():
                try:
                    gen.write_case(c, log_dir)
                except RuntimeError as err:  # a case the generator cannot fly counts as wrong, the others still run
                    gen_failed[c["name"]] = str(err)
    for c in chosen:
        if c["name"] in gen_failed:
            rep, dt, err = None, 0.0, []
        else:
            rep, dt, err = run_validate(vtvl, log_dir / f"{c['name']}.csv", log_dir / "reports" / c["name"])
        if c["name"] in gen_failed:
            ok, note, verdict, named = False, f"generation failed: {gen_failed[c['name']]}", "-", []
        elif rep is None:
            ok, note, verdict, named = False, f"workflow failed: {err[0] if err else ''}", "-", []
        else:
            ok, note = judge(c, rep)
            verdict, named = rep.get("verdict"), [e["name"] for e in rep.get("effects", [])]
        rows.append({"case": c["name"], "kind": c["kind"], "expected": c["expected"],
                     "hidden": sorted(c["effects"]) + sorted(f"{k} (out of library)" for k in c["extra"]),
                     "verdict": verdict, "named": named, "right": ok, "note": note, "seconds": dt,
                     "contract_lists_kind": c["contract_lists_kind"]})
        r = rows[-1]
        print(f"{'RIGHT' if ok else 'WRONG'}  {r['case']:34s} {r['kind']:12s} hidden={','.join(r['hidden']) or '-':40s} "
              f"verdict={verdict!s:26s} named={','.join(named) or '-':30s} {dt:5.1f}s  {note}", file=out, flush=True)
    n_right = sum(r["right"] for r in rows)
    listed = [r for r in rows if r["contract_lists_kind"]]
    print(f"\nscore: {n_right}/{len(rows)} = {n_right / len(rows):.1%} right"
          f"  (on the kinds the contract's table lists: {sum(r['right'] for r in listed)}/{len(listed)})", file=out)
    return n_right / len(rows), rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("log_dir")
    ap.add_argument("--generate", action="store_true", help="write the missing logs first (gen.py)")
    ap.add_argument("--cases", help="comma-separated case names (default: all)")
    ap.add_argument("--threshold", type=float, default=0.95, help="exit 1 below this fraction right")
    ap.add_argument("--vtvl", help="the vtvl executable (default: the repo's .venv/bin/vtvl)")
    ap.add_argument("--json", help="also write the rows to this file")
    a = ap.parse_args(argv)
    frac, rows = score(a.log_dir, a.cases.split(",") if a.cases else None, a.vtvl, a.generate)
    if a.json:
        Path(a.json).write_text(json.dumps(rows, indent=1))
    return 0 if frac >= a.threshold else 1


if __name__ == "__main__":
    sys.exit(main())
