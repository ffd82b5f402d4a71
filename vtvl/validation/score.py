"""Whether a discrepancy report is right about a log whose truth is known
(measured-data.md, "A log is judged right when"): for hidden effects the
verdict `explained`, exactly the hidden effects named, every scored
parameter within the table's tolerance and the gap at least halved; for a
clean log `no significant discrepancy` and nothing named; for an effect
outside the library `unexplained` and no library effect named as its cause.
"""
from __future__ import annotations

from vtvl.validation.effects import within_tolerance


def judge(report: dict, hidden: dict, outside_library: bool = False) -> tuple[bool, str]:
    """(right, why) of a report (report.json as a dict) against the truth."""
    verdict = report["verdict"]
    named = {e["name"]: e["parameters"] for e in report["effects"]}
    if outside_library:
        if verdict != "unexplained":
            return False, f"verdict {verdict!r}, expected 'unexplained'; named {sorted(named)}"
        if named:
            return False, f"named {sorted(named)} as the cause of an effect outside the library"
        return True, "unexplained, nothing named"
    if not hidden:
        if verdict != "no significant discrepancy" or named:
            return False, f"clean log: verdict {verdict!r}, named {sorted(named)}"
        return True, "clean: no significant discrepancy"
    if verdict != "explained":
        return False, f"verdict {verdict!r}, expected 'explained'; named {sorted(named)}"
    if set(named) != set(hidden):
        return False, f"named {sorted(named)}, hidden {sorted(hidden)}"
    msgs = []
    for name, true in hidden.items():
        ok, msg = within_tolerance(name, named[name], true)
        if not ok:
            return False, f"{name}: {msg}"
        msgs.append(f"{name}: {msg}")
    before, after = report["gap_before"]["value"], report["gap_after"]["value"]
    if not after <= 0.5 * before:
        return False, f"gap {before:.4g} -> {after:.4g}: not halved"
    return True, "; ".join(msgs) + f"; gap {before:.4g} -> {after:.4g}"
