"""The identification report: a self-contained folder with README.md and PNG plots.

* held-out error per channel before and after (RMSE and normalised by the RMS of
  the measured quantity), ``heldout_error.png``;
* the candidate table with the decision criteria;
* parameters with uncertainty; confounded pairs with the separating manoeuvre;
* per channel: residual time series before/after (held-out window shaded) and
  its autocorrelation before/after, ``residual_<channel>.png``.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from .effects import EFFECTS
from .evidence import lines
from .identify import public
from .report_html import write_html
from .channel_names import CHANNELS
from .statistics import acf


def _fig():
    import matplotlib  # lazy: Matplotlib only when plotting
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # lazy: after the backend is chosen
    return plt


def write_report(folder, result: dict, log_path, model_path, applied: dict | None = None,
                 after_residual: dict | None = None) -> Path:
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    plt = _fig()
    D, S, theta = result["_design"], result["_S"], result["_theta"]
    sig = D.sig
    pngs = []
    # held-out error
    chans = [c for c in D.names if c in result["rmse_before"]]
    if chans:
        fig, ax = plt.subplots(figsize=(7, 3.2))
        x = np.arange(len(chans))
        ax.bar(x - 0.2, [result["normalised_before"][c] for c in chans], 0.4, label="before")
        ax.bar(x + 0.2, [result["normalised_after"][c] for c in chans], 0.4, label="after")
        ax.set_xticks(x, chans, rotation=20)
        ax.set_ylabel("held-out RMSE / RMS of the quantity")
        ax.set_yscale("log")
        ax.legend(fontsize=LEGEND)
        ax.set_title("held-out error per channel")
        fig.tight_layout()
        fig.savefig(folder / "heldout_error.png", dpi=90)
        plt.close(fig)
        pngs.append("heldout_error.png")
    t = sig.t
    dec = max(1, int(round(0.01 / sig.dt)))
    for c in D.names:
        m = D.M[c] & (D.train | D.test)
        if m.sum() < 10:
            continue
        r0 = D.residual([], np.zeros(0), c) * D.scale[c]
        r1 = D.residual(S, theta, c) * D.scale[c]
        fig, (a1, a2) = plt.subplots(2, 1, figsize=(8, 5))
        y0, y1 = np.where(m, r0, np.nan), np.where(m, r1, np.nan)
        a1.plot(t[::dec], y0[::dec], lw=0.6, color="0.6", label="before")
        a1.plot(t[::dec], y1[::dec], lw=0.6, color="C0", label="after")
        if D.test.any():
            a1.axvspan(t[D.test][0], t[D.test][-1], color="C1", alpha=0.12, label="held out")
        floor = D.floor.get(c, 0.0)
        if floor > 0:                   # the sensors' noise floor of the channel (floor.py): ±1 sigma
            a1.axhspan(-floor, floor, color="C2", alpha=0.15, label=f"noise floor ±{floor:.3g}")
        a1.set_xlabel("t [s]")
        a1.set_ylabel(f"{c} [{_unit(result, c)}]")
        a1.legend(loc="upper right", fontsize=LEGEND)
        nl = int(min(5.0 / sig.dt, m.sum() - 1))
        lags = np.arange(nl + 1) * sig.dt
        a2.plot(lags, acf(r0[m], nl), color="0.6", label="before")
        a2.plot(lags, acf(r1[m], nl), color="C0", label="after")
        a2.axhline(0, color="k", lw=0.5)
        a2.set_xlabel("lag [s]")
        a2.set_ylabel("autocorrelation")
        a2.legend(loc="upper right", fontsize=LEGEND)
        fig.tight_layout()
        name = f"residual_{c}.png"
        fig.savefig(folder / name, dpi=80)
        plt.close(fig)
        pngs.append(name)
    md = _markdown(result, log_path, model_path, applied, after_residual, pngs, sizes(result))
    (folder / "README.md").write_text(md, encoding="utf-8")
    (folder / "decision.json").write_text(json.dumps(public(result), indent=2, sort_keys=True) + "\n")
    write_html(folder, md, result["outcome"])      # the same report as one page to share (report.html)
    return folder


LEGEND = 9          # legend font size [pt] of the figures


def _unit(result: dict, c: str) -> str:
    """A channel's unit: the design's (a manipulator joint's channel: N m, or N if prismatic)."""
    D = result.get("_design")
    return D.chans[c].unit if D is not None and c in D.chans else CHANNELS[c][0] if c in CHANNELS else ""


def sizes(result: dict) -> dict:
    """Physical size of each effect found: per channel it acts on, the RMS (and the largest
    magnitude) over the log of the force, moment or rate it adds, in the channel's unit —
    what f_rr = 0.04 means on this machine and manoeuvre (e.g. ~1.4 kN of traction)."""
    D, S, theta = result.get("_design"), result.get("_S") or [], result.get("_theta")
    if D is None or not S:
        return {}
    out = {}
    per = D.params(S, theta)
    for e in S:
        J = D.cols_of([e])
        for c in D.names:
            m = D.M[c] & (D.train | D.test)
            part = np.zeros(len(m))
            if J:
                part = part + D.X[c][:, J] @ per[e]
            if e in D.off and c in D.off[e]:
                part = part + D.off[e][c]
            part = part[m] * D.scale[c]
            if part.size and np.any(part):
                out.setdefault(e, {})[c] = {"rms": float(np.sqrt(np.mean(part ** 2))),
                                            "max": float(np.max(np.abs(part))), "unit": _unit(result, c)}
    return out


def effects_snippet(result: dict) -> str:
    """The [effects] tables to paste into the model file (what --apply writes)."""
    lines = []
    for e in result["effects"]:
        if e.get("measurement"):
            continue
        lines.append(f"[effects.{e.get('effect', e['id'])}]")      # (one found in another joint: <id>@<joint>)
        lines += [f"{k} = {float(v):.6g}" for k, v in e["parameters"].items()]
        lines += [f'{k} = "{v}"' for k, v in e.get("options", {}).items()]
    return "\n".join(lines)


def _param_unit(effect_id: str, name: str) -> str:
    eff = EFFECTS.get(effect_id.partition("@")[0])
    return eff.unit_of(name) if eff is not None else ""


def _num(x, fmt=".4g"):
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "–"
    return format(x, fmt)


def structure_line(u: dict) -> str:
    """One line on what remains in an unexplained channel (identify/explain.py remaining_structure)."""
    parts = [f"{u['channel']}:"]
    if u.get("offset"):
        o = u["offset"]
        parts.append(f"a constant offset {o['mean']:+.4g} ± {o['se']:.2g} ({abs(o['mean']) / o['floor']:.2f} × the "
                     "noise floor)")
    if u.get("wheels"):
        w = u["wheels"]
        what = "the wheel" if w["pattern"] == "wheel" else f"the {w['pattern']}"
        if w.get("evidence") == "sliding_friction":
            wp = u["warp"]
            gs = ", ".join(f"{x} {g:.3g}" for x, g in wp["gains"].items())
            parts.append(f"the diagonal {' / '.join(w['wheels'])} carries less load than a rigid chassis on equal "
                         f"tyres puts on it (each sliding wheel's friction over the model's load: {gs}; contrast "
                         f"{wp['contrast']:+.3g} ± {wp['se']:.2g}): one of its tyres softer or smaller than the "
                         "others (or one of the other diagonal's larger or stiffer)")
        elif w.get("evidence") == "contact_height":
            hs = ", ".join(f"{x} {1e3 * u['by_wheel_height'][x]['mean']:+.3g}" for x in w["wheels"])
            parts.append(f"{what} {' / '.join(w['wheels'])} stands apart from the others (nominal contact point "
                         f"above the ground against the wheels' mean, mm: {hs}: {w['lowest']}'s tyre smaller or "
                         "softer than the others, the machine leaning onto it; wheel_radius tried, see rejected)")
        else:
            slips = ", ".join(f"{x} {u['by_wheel'][x]['mean']:+.3g}" for x in w["wheels"])
            parts.append(f"{what} {' / '.join(w['wheels'])} slips apart from the others (mean slip where it grips, "
                         f"m/s: {slips}; wheel_radius tried, see rejected)")
    if "spectrum_peak_hz" in u:
        parts.append(f"spectrum peak {u['spectrum_peak_hz']:.3g} Hz ({100 * u['spectrum_peak_share']:.0f} % of the power)")
    if u.get("correlates"):
        parts.append("correlates with " + ", ".join(f"{k} (r = {v:+.2f})" for k, v in list(u["correlates"].items())[:3]))
    lag = u.get("best_lag") or {}
    if lag.get("signal"):
        parts.append(f"strongest at a lag of {lag['lag_s']:+.3f} s against {lag['signal']} (r = {lag['r']:+.2f})")
    return " ".join(parts[:1]) + " " + "; ".join(parts[1:])


def _markdown(result, log_path, model_path, applied, after_residual, pngs, size=None) -> str:
    L = [f"# Identification report: `{Path(log_path).name}`", "",
         f"- log: `{log_path}`", f"- model: `{model_path}`",
         f"- held-out window: the last {result['holdout']:.3g} s (never used for fitting or selection)",
         f"- **outcome: {result['outcome']}**", ""]
    if lines(result):
        L += ["## Sensor frames, data quality, what was not checked", ""] + [f"- {x}" for x in lines(result)] + [""]
    if result["effects"]:
        L += ["## Effects found", "", "| effect | parameter | value | unit | ± σ (block bootstrap) | systematic | "
              "detection limit | inclusion |", "|---|---|---|---|---|---|---|---|"]
        for e in result["effects"]:
            for k, v in e["parameters"].items():
                L.append(f"| {e['id']}{' (sensor)' if e.get('measurement') else ''} | {k} | {_num(v)} | "
                         f"{_param_unit(e['id'], k) or '–'} | "
                         f"{_num(e['uncertainty'].get(k))} | {_num(e.get('systematic', {}).get(k))} | "
                         f"{_num(e.get('detection_limit', {}).get(k))} | {_num(e.get('inclusion'), '.2f')} |")
        if size:
            L += ["", "Physical size (what each effect adds to the channels it acts on, over this log):", "",
                  "| effect | channel | RMS | largest | unit |", "|---|---|---|---|---|"]
            for eid, chans in size.items():
                for c, v in chans.items():
                    L.append(f"| {eid} | {c} | {_num(v['rms'], '.3g')} | {_num(v['max'], '.3g')} | {v['unit']} |")
        snippet = effects_snippet(result)
        if snippet and not applied:
            L += ["", "To add them to the model, paste into the model file:", "", "```toml", snippet, "```", "",
                  f"or let identify write them and regenerate: `ssmm identify {log_path} --model {model_path} --apply`"]
        L += ["", "Systematic: the largest deviation from the estimate of the estimates from the log's first "
              "and second half and with the smoothing window halved and doubled (a drift larger than σ is a "
              "model error or a changing effect, not noise).  Detection limit: the smallest magnitude this "
              "log would have revealed.", ""]
    if result["withheld"]:
        L += ["Not named (their channel keeps an unexplained structure): "
              + ", ".join(e["id"] for e in result["withheld"]), ""]
    if result["confounded"]:
        L += ["## Confounded", ""]
        for c in result["confounded"]:
            L.append(f"- {c['effects'][0]} vs {c['effects'][1]} (regressor correlation {c['correlation']:.2f}): "
                     f"separate them by {c['separate_by']}")
        L.append("")
    if result["unexplained_channels"]:
        L += ["## Unexplained", "", "Channels with structure left (Ljung–Box p < threshold and predictable "
              "above the sensors' floor); no library effect explains it:", ""]
        for u in result.get("unexplained", []):
            L.append("- " + structure_line(u))
        L.append("")
    if result.get("rejected"):
        L += ["## Tried and rejected", ""] + [f"- {x['id']}: {x['reason']}" for x in result["rejected"]] + [""]
    for c, why in result.get("left_out", {}).items():
        L += [f"Channel {c} left out: {why}", ""]
    L += ["## Held-out error per channel", "", "| channel | unit | RMSE before | RMSE after | normalised before | "
          "normalised after |", "|---|---|---|---|---|---|"]
    for c, v in result["rmse_before"].items():
        L.append(f"| {c} | {_unit(result, c)} | {_num(v)} | {_num(result['rmse_after'][c])} | "
                 f"{_num(result['normalised_before'][c])} | {_num(result['normalised_after'][c])} |")
    L += ["", "Normalised: RMSE divided by the RMS of the channel's measured quantity.", ""]
    L += ["## Candidates (each alone against the model, training data)", "",
          "| effect | ΔBIC_eff | p (LR) | blocked-CV gain | share explained | in bounds | inclusion | estimate |",
          "|---|---|---|---|---|---|---|---|"]
    for e, row in sorted(result["candidates"].items(), key=lambda kv: -kv[1].get("dbic", -1e18)):
        est = ", ".join(f"{k} = {_num(v)}" for k, v in (row.get("values") or {}).items())
        if not row["excited"]:
            L.append(f"| {e} | – | – | – | – | – | – | {row['note']} |")
            continue
        L.append(f"| {e} | {_num(row['dbic'], '.1f')} | {_num(row['p'], '.2g')} | {_num(row['cv_gain'], '.3f')} | "
                 f"{_num(row['explained'], '.3f')} | {'yes' if row['in_bounds'] else 'no'} | "
                 f"{_num(result['inclusion'][e], '.2f')} | {est} |")
    L += ["", "Rule: an effect enters (forward selection) when ΔBIC_eff > threshold, the likelihood-ratio test "
          "is significant after Bonferroni correction, the blocked cross-validation error falls, and the "
          "estimate is within its physical bounds; it is kept when its bootstrap inclusion probability is "
          "high enough.  See ssmm/data/identify/ (selection.py, confidence.py).", ""]
    L += ["## Whiteness of the final residual (Ljung–Box on the decimated series)", "",
          "| channel | p |", "|---|---|"]
    for c, p in result["whiteness_p"].items():
        L.append(f"| {c} | {_num(p, '.3g')} |")
    L.append("")
    if applied:
        L += ["## Applied", "", f"- model file: `{applied['model']}`",
              f"- effects written: {', '.join(applied['effects']) or 'none'}",
              f"- code regenerated into: `{applied.get('generated')}` ({len(applied.get('written', []))} file(s))", ""]
        if applied.get("note"):
            L += [f"- {applied['note']}", ""]
    if after_residual:
        L += ["## Residual of the updated model (whole log)", "", "| channel | RMS | bias | whiteness p |",
              "|---|---|---|---|"]
        for c, s in after_residual["channels"].items():
            L.append(f"| {c} | {_num(s.get('rms'))} | {_num(s.get('bias'))} | {_num(s.get('whiteness_p'), '.3g')} |")
        L.append("")
    L += ["## Figures", ""] + [f"![{p}]({p})" for p in pngs] + [""]
    return "\n".join(L)
