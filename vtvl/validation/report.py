"""report.html: a self-contained page (residual plots before/after embedded as base64 PNG)."""
from __future__ import annotations

import base64
import html
import io
import json
from pathlib import Path

import numpy as np


def residual_figure(result, channels=None) -> bytes:
    """PNG: residuals (in noise sigmas) before and after, per channel, held-out samples."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    p = result.problem
    chans = [c for c in p.channels if channels is None or c.name in channels]
    per_b = result.report["gap_before"]["per_channel"]
    chans.sort(key=lambda c: -per_b.get(c.name, 0))
    chans = chans[:6]
    fig, axes = plt.subplots(len(chans), 1, figsize=(9, 1.9 * len(chans) + 0.6), sharex=True, squeeze=False)
    for ax, ch in zip(axes[:, 0], chans):
        h = ch.hold
        rb = result.residuals_before[ch.name] / ch.sigma
        ra = result.residuals_after[ch.name] / ch.sigma
        ax.plot(ch.t[h], rb[h], ".", ms=1.5, color="tab:red", alpha=0.6, label="before")
        ax.plot(ch.t[h], ra[h], ".", ms=1.5, color="tab:blue", alpha=0.6, label="after")
        ax.axhspan(-2, 2, color="0.85", zorder=0, label="+-2 sigma noise")
        lim = max(4.0, float(np.nanpercentile(np.abs(rb[h]), 99.5)) * 1.1) if h.any() else 4.0
        ax.set_ylim(-lim, lim)
        ax.set_ylabel(f"{ch.name}\n[sigma]", fontsize=7)
        ax.grid(alpha=0.3)
    for w in result.report["where"]:
        for ax, ch in zip(axes[:, 0], chans):
            if ch.name == w["channel"]:
                ax.axvspan(w["t_start_s"], w["t_end_s"], color="orange", alpha=0.15)
    axes[0, 0].legend(loc="upper right", fontsize=7, markerscale=5, ncol=3)
    axes[-1, 0].set_xlabel("time [s]")
    fig.suptitle(f"{result.report['log']}: residual / sensor noise, held-out samples "
                 f"(gap {result.report['gap_before']['value']:.3g} -> {result.report['gap_after']['value']:.3g})",
                 fontsize=9)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90)
    plt.close(fig)
    return buf.getvalue()


def write_html(result, path: Path) -> Path:
    r = result.report
    png = base64.b64encode(residual_figure(result)).decode()
    rows = "".join(
        f"<tr><td>{html.escape(k)}</td><td>{v:.4g}</td><td>{r['gap_after']['per_channel'].get(k, 0):.4g}</td></tr>"
        for k, v in r["gap_before"]["per_channel"].items())
    eff = "".join(
        f"<tr><td>{html.escape(e['name'])}</td><td><code>{html.escape(json.dumps(e['parameters']))}</code></td>"
        f"<td>{e['evidence']['score']:.1f}</td><td>{html.escape(str(e['evidence']['runner_up']))}</td>"
        f"<td>{(e['evidence']['runner_up_score'] or 0):.1f}</td></tr>" for e in r["effects"]) or \
        "<tr><td colspan=5>none</td></tr>"
    wh = "".join(f"<tr><td>{html.escape(w['channel'])}</td><td>{w['t_start_s']:.1f} - {w['t_end_s']:.1f} s</td>"
                 f"<td>{html.escape(w['note'])}</td></tr>" for w in r["where"]) or "<tr><td colspan=3>-</td></tr>"
    steps = ""
    for i, s in enumerate(result.search.steps):
        items = "".join(f"<li>{html.escape(f.name)}: score {f.score:.1f}, held-out chi2 drop {f.drop:.1f} "
                        f"({100 * f.explained_fraction:.0f} % of the excess){' - significant' if f.significant else ''}"
                        f"</li>" for f in s.ranked)
        steps += f"<h3>Step {i + 1}: {'added ' + s.accepted.name if s.accepted else 'nothing significant'}</h3><ul>{items}</ul>"
    doc = f"""<!doctype html><html><head><meta charset="utf-8"><title>vtvl discrepancy: {html.escape(r['log'])}</title>
<style>body{{font-family:sans-serif;max-width:1000px;margin:2em auto}}td,th{{border:1px solid #ccc;padding:3px 8px;font-size:13px}}
table{{border-collapse:collapse;margin:1em 0}}</style></head><body>
<h1>Discrepancy report: {html.escape(r['log'])}</h1>
<p>Kind <b>{html.escape(result.log.kind)}</b>. Verdict: <b>{html.escape(r['verdict'])}</b>.
Gap ({html.escape(r['gap_before']['metric'])}): {r['gap_before']['value']:.4g} before,
{r['gap_after']['value']:.4g} after.</p>
<h2>Effects named</h2><table><tr><th>effect</th><th>parameters</th><th>score</th><th>runner-up</th><th>its score</th></tr>{eff}</table>
<p>{html.escape(result.report['effects'][0]['evidence']['criterion']) if r['effects'] else ''}</p>
<h2>Where</h2><table><tr><th>channel</th><th>time</th><th>note</th></tr>{wh}</table>
<h2>Gap per channel</h2><table><tr><th>channel</th><th>before</th><th>after</th></tr>{rows}</table>
<h2>Residuals</h2><img alt="residuals before and after" src="data:image/png;base64,{png}">
<h2>Search</h2>{steps or '<p>No search: the model agrees with the data within the noise.</p>'}
<p>Updated model: <code>{html.escape(r['updated_vehicle'])}</code></p>
</body></html>"""
    path.write_text(doc)
    return path
