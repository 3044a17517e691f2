"""One self-contained HTML report (every plot an embedded PNG) of the identification loop.

Sections: data and model; compare (fit %, RMSE, max error per mode and joint) with overlays;
residuals over time and against the state; the failure map; residual whiteness; the ranked
candidates of ``diagnose`` with the verdict and the residual's structure; the ladder
(nominal -> +effect 1 -> ...) with held-out fit %; the parameter table with 95 % intervals.
"""

from __future__ import annotations

import base64
import html
import io
import json
from pathlib import Path
from typing import Sequence

import numpy as np

from huminitive_env.atomic import atomic_path, write_text_atomic
from huminitive_env.identify.compare import Comparison, compare
from huminitive_env.identify.diagnose import Diagnosis, diagnose
from huminitive_env.identify.fit import LoopResult, identify_loop
from huminitive_env.identify.residual import Bundle
from huminitive_env.identify.io import Measurement
from huminitive_env.identify.model import Model

__all__ = ["report", "build_html"]


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _png_bytes(fig) -> bytes:
    plt = _plt()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=80, bbox_inches="tight")
    plt.close(fig)
    return buf.getvalue()


class _Images:
    """Embeds figures as base64 PNG; keeps the bytes by name when ``keep`` (``report --figures``)."""

    def __init__(self, keep: bool = False):
        self.keep = keep
        self.files: dict[str, bytes] = {}

    def __call__(self, fig, name: str) -> str:
        data = _png_bytes(fig)
        if self.keep:
            self.files[f"{name}.png"] = data
        return (f"<img alt='{_esc(name)}' src='data:image/png;base64," + base64.b64encode(data).decode() + "'/>")


def _esc(x) -> str:
    return html.escape(str(x))


def _table(header: Sequence[str], rows: Sequence[Sequence]) -> str:
    h = "".join(f"<th>{_esc(c)}</th>" for c in header)
    body = "".join("<tr>" + "".join(f"<td>{_esc(c)}</td>" for c in r) + "</tr>" for r in rows)
    return f"<table><tr>{h}</tr>{body}</table>"


def _fmt(x, nd=4):
    if x is None:
        return "-"
    if isinstance(x, float):
        return f"{x:.{nd}g}"
    return str(x)


def _overlay(mode, joints, title):
    plt = _plt()
    nj = len(joints)
    fig, ax = plt.subplots(nj, 1, figsize=(10, 1.9 * nj), sharex=True, squeeze=False)
    m = np.flatnonzero(mode.mask)
    m = m[:: max(1, len(m) // 4000)]
    for j, name in enumerate(joints):
        a = ax[j, 0]
        a.plot(mode.t[m], mode.measured[m, j], lw=0.8, label="measured")
        a.plot(mode.t[m], mode.model[m, j], lw=0.8, label="model")
        a.set_ylabel(f"{name} [{mode.unit}]")
        a.grid(alpha=0.3)
    ax[0, 0].legend(fontsize=8, loc="upper right")
    ax[0, 0].set_title(title)
    ax[-1, 0].set_xlabel("t [s]")
    return fig


def _residual_state(b, r, joints):
    plt = _plt()
    nj = len(joints)
    v = b.valid
    fig, ax = plt.subplots(nj, 3, figsize=(11, 2.1 * nj), squeeze=False)
    units = b.ctx.position_units
    for j, name in enumerate(joints):
        ax[j, 0].plot(b.t[v], r[v, j], lw=0.5)
        ax[j, 0].set_ylabel(f"{name} [{'N m' if units[j] == 'rad' else 'N'}]")
        ax[j, 1].set_xlabel(f"qd [{units[j]}/s]", fontsize=7)
        ax[j, 2].set_xlabel(f"q [{units[j]}]", fontsize=7)
        ax[j, 1].scatter(b.qd[v, j], r[v, j], s=1, alpha=0.3)
        ax[j, 2].scatter(b.q[v, j], r[v, j], s=1, alpha=0.3)
        for a in ax[j]:
            a.grid(alpha=0.3)
    ax[0, 0].set_title("torque (force) residual vs time")
    ax[0, 1].set_title("vs velocity qd")
    ax[0, 2].set_title("vs position q")
    return fig


def _failure_plot(fmap, joints):
    plt = _plt()
    nj = len(joints)
    fig, ax = plt.subplots(1, nj, figsize=(max(4.0 * nj, 6.5), 3.6), squeeze=False)
    for j, name in enumerate(joints):
        regs = fmap[name]["regions"][:5]
        labels = [r["region"][:40] for r in regs]
        y = np.arange(len(regs))
        a = ax[0, j]
        a.barh(y - 0.2, [100 * r["error_share"] for r in regs], 0.4, label="error share")
        a.barh(y + 0.2, [100 * r["sample_share"] for r in regs], 0.4, label="sample share")
        a.set_yticks(y, labels, fontsize=6)
        a.invert_yaxis()
        a.set_xlabel("%")
        a.set_title(name)
    ax[0, 0].legend(fontsize=7)
    fig.tight_layout()
    return fig


def _whiteness_plot(wh, joints):
    plt = _plt()
    fig, ax = plt.subplots(figsize=(8, 2.8))
    for name, jw in zip(joints, wh["joints"]):
        ax.plot(np.arange(1, len(jw["acf"]) + 1), jw["acf"], marker=".", lw=0.8, label=name)
    ax.axhline(wh["band"], color="k", ls=":")
    ax.axhline(-wh["band"], color="k", ls=":")
    ax.set(xlabel=f"lag [x {wh['step']} samples]", ylabel="autocorrelation", title="residual whiteness (95 % band)")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    return fig


def _ladder_plot(steps, joints):
    """The numbers the loop keeps a step by: held-out torque RMSE [N m] and simulated motion error, per joint."""
    plt = _plt()
    fig, ax = plt.subplots(1, 2, figsize=(11, 3.4))
    x = np.arange(len(steps))
    for j in joints:
        ax[0].plot(x, [s.heldout_rmse[j] for s in steps], marker="o", label=j)
        sims = [s.sim_error_kept_by for s in steps]
        if sims[0]:
            ax[1].plot(x, [d[j] if d and d.get(j) is not None else np.nan for d in sims], marker="o", label=j)
    for a, t in zip(ax, ("held-out torque RMSE [N m] (inverse dynamics)",
                         "held-out simulated motion RMSE [rad] (0.25 s open-loop windows, geometric mean)")):
        a.set_xticks(x, [s.label for s in steps], rotation=20, fontsize=8)
        a.set_yscale("log")
        a.set_title(t, fontsize=9)
        a.grid(alpha=0.3, which="both")
        a.legend(fontsize=8)
    fig.tight_layout()
    return fig


CSS = """body{font-family:sans-serif;max-width:1100px;margin:2em auto;color:#222}
table{border-collapse:collapse;margin:0.6em 0;font-size:0.85em}td,th{border:1px solid #bbb;padding:2px 6px}
th{background:#eee}h2{border-bottom:1px solid #ccc;margin-top:1.6em}.verdict{font-size:1.1em;background:#f4f4d8;
padding:0.5em}img{max-width:100%}"""


def build_html(meas: Measurement, model: Model, comp: Comparison, diag: Diagnosis, loop: LoopResult | None,
               title: str = "huminitive-id report", images: _Images | None = None) -> str:
    """The report as one HTML string; ``images`` collects the plots' PNG bytes by name if asked."""
    img = images if images is not None else _Images()
    joints = list(comp.joints)
    parts = [f"<!doctype html><html><head><meta charset='utf-8'><title>{_esc(title)}</title><style>{CSS}</style>"
             "</head><body>", f"<h1>{_esc(title)}</h1>"]
    parts.append(_table(["item", "value"], [
        ["data", meas.source], ["samples", f"{meas.n} at {meas.sample_rate_hz:g} Hz ({meas.duration_s:.1f} s)"],
        ["joints", ", ".join(joints)], ["input", meas.input], ["model", f"{model.ctx.name}: {model.describe()}"]]))
    parts.append("<h2>Compare</h2>")
    rows = []
    for mode, res in comp.modes.items():
        for j in joints:
            pj = res.per_joint[j]
            rows.append([mode, j, _fmt(pj["fit_percent"], 4), _fmt(pj["rmse"]), _fmt(pj["max_error"]), res.unit])
    parts.append(_table(["mode", "joint", "fit %", "RMSE", "max error", "unit"], rows))
    for k, why in comp.skipped.items():
        parts.append(f"<p>{_esc(k)} skipped: {_esc(why)}</p>")
    for mode, res in comp.modes.items():
        parts.append(img(_overlay(res, joints, f"{mode}: {res.quantity} ({res.note})"), f"overlay_{mode}"))
    b = diag.bundle
    base_r = b.base_residual()
    parts.append("<h2>Residual against the state</h2>")
    parts.append(img(_residual_state(b, base_r, joints), "residual_state"))
    parts.append("<h2>Failure map</h2><ul>")
    for j in joints:
        for r in diag.failure[j]["regions"][:3]:
            parts.append(f"<li>{_esc(r['text'])}</li>")
    parts.append("</ul>")
    parts.append(img(_failure_plot(diag.failure, joints), "failure_map"))
    parts.append("<h2>Residual whiteness</h2>")
    parts.append(img(_whiteness_plot(diag.whiteness, joints), "whiteness"))
    parts.append("<h2>Which effect is missing?</h2>")
    parts.append(f"<p class='verdict'>{_esc(diag.message)}</p>")
    for w in diag.warnings:
        parts.append(f"<p><b>Warning:</b> {_esc(w)}</p>")
    if diag.robust:
        parts.append(f"<p>Robust fit: {_esc(diag.robust.get('why', ''))}</p>")
    if diag.runs:
        parts.append(f"<p>{len(diag.runs['names'])} runs; held out whole: {_esc(', '.join(diag.runs['heldout']))}</p>")
        models = [("nominal", model)] + ([("identified", loop.model)] if loop is not None and loop.added else [])
        rows = []
        for label, mm in models:
            bb = b if mm is model else Bundle(mm, meas, jacobians=any(e.has_hook("id_shift") for e in mm.effects))
            r = bb.base_residual()
            for name, (a, e) in zip(diag.runs["names"], bb.runs):
                v = bb.valid[a:e]
                rms = np.sqrt(np.mean(r[a:e][v] ** 2, axis=0)) if v.any() else np.full(len(joints), np.nan)
                rows.append([label, name, "held out" if name in diag.runs["heldout"] else "training"] +
                            [_fmt(float(x)) for x in rms])
        parts.append("<h3>Per-run torque residual RMS [N m]</h3>")
        parts.append(_table(["model", "run", "role"] + joints, rows))
    rows = []
    for c in diag.candidates:
        rows.append([c.action, c.effect, ", ".join(c.joints), f"{100 * c.heldout_error_reduction:.1f} %",
                     f"{c.delta_bic:.0f}", "yes" if c.accepted else "no", c.evidence["signature"][:90]])
    parts.append(_table(["action", "effect", "joints", "held-out error removed", "delta BIC", "accepted",
                         "signature"], rows))
    if diag.structure_text:
        parts.append("<h3>Structure of the residual</h3><ul>" +
                     "".join(f"<li>{_esc(s)}</li>" for s in diag.structure_text) + "</ul>")
    if loop is not None:
        parts.append("<h2>Ladder: add the effect, refit, watch the error fall</h2>")
        rows = []
        for s in loop.ladder:
            sim = s.sim_error_kept_by or {}
            rows.append([s.label, s.model.describe(), f"{s.mean_heldout_fit_percent:.2f}"] +
                        [_fmt(s.heldout_rmse[j]) for j in joints] + [_fmt(sim.get(j)) for j in joints])
        parts.append(_table(["step", "model", "mean held-out fit %"] + [f"RMSE {j} [N m]" for j in joints] +
                            [f"sim {j} [rad]" for j in joints], rows))
        parts.append("<p>A step is kept only if the held-out torque RMSE and the simulated held-out motion error "
                     "both fall, pooled over the joints, and no joint rises beyond its noise floor.</p>")
        for dr in getattr(loop, "dropped", []):
            parts.append(f"<p>Not kept: {_esc(dr['label'])}: {_esc('; '.join(dr['reasons']))}</p>")
        parts.append(img(_ladder_plot(loop.ladder, joints), "ladder"))
        parts.append("<h2>Identified parameters (95 % intervals)</h2>")
        rows = []
        for f in loop.fits[-1:]:
            for r in f.parameters():
                ci = r["ci95"]
                rows.append([r["effect"], r["parameter"], r["joint"], _fmt(r["value"]),
                             "not identifiable" if ci is None else f"[{ci[0]:.4g}, {ci[1]:.4g}]", r["unit"]])
        parts.append(_table(["effect", "parameter", "joint", "value", "95 % interval", "unit"], rows))
        rep = loop.rounds[-1]
        parts.append(f"<p>After the loop: {_esc(rep.message)}</p>")
    parts.append("<h2>Method</h2><pre>" + _esc(json.dumps(diag.as_dict()["method"], indent=1)) + "</pre>")
    parts.append("</body></html>")
    return "\n".join(parts)


def report(meas: Measurement, model: Model, out: str | Path, *, loop: bool = True, max_rounds: int = 3,
           figures: str | Path | None = None, loss: str = "auto") -> dict:
    """Run compare, diagnose and (``loop``) the identification loop; write one HTML file.

    ``figures``: also write each plot as a PNG into this folder (``failure_map.png``,
    ``ladder.png``, ``overlay_<mode>.png``, ``residual_state.png``, ``whiteness.png``).
    """
    comp = compare(meas, model)
    diag = diagnose(meas, model, loss=loss)
    lp = identify_loop(meas, model, max_rounds=max_rounds, first=diag, loss=loss) if loop else None
    images = _Images(keep=figures is not None)
    text = build_html(meas, model, comp, diag, lp, images=images)
    written = []
    if figures is not None:
        for name, data in images.files.items():
            with atomic_path(Path(figures) / name) as tmp:
                tmp.write_bytes(data)
            written.append(str(Path(figures) / name))
    write_text_atomic(out, text)
    return {"report": str(out), "figures": written, "verdict": diag.verdict, "message": diag.message,
            "ladder": [s.as_dict() for s in lp.ladder] if lp else None, "bytes": len(text)}
