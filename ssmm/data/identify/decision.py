"""The decision (steps 3-8 of the method, ssmm/data/identify/__init__.py): on the design of the
candidates, the candidate table (each effect alone), the selection (selection.py) and its
bootstrap (confidence.py), confounding, the judgement of what remains in every channel
(white, predictable, above the sensors' floor, offset, a look-alike of a library effect) and of
the wheel loads (a diagonal warp: ``wheel_loads``, offsets.diagonal_loads), the held-out error
before and after, and the outcome with the effects found, withheld and rejected."""
from __future__ import annotations

import math

import numpy as np

from .. import offsets
from ..channels import unusable
from ..smoothing import sg_window
from ..statistics import ar_structure, ljung_box
from .candidates import options_of
from .confidence import bootstrap, detection_limit, with_halves_and_limits
from .explain import rejection_reason, remaining_structure, separating_manoeuvre
from .fit import Design, model_values
from .selection import Selector, cv_folds, neff_ratio, select, touched
from .settings import Settings


def decide(D: Design, sig, model, st: Settings, hold: float, floor_with=None, offsets_with=None) -> dict:
    """The decision on the design D of the log's signals `sig`; ``floor_with(S, θ)``: the
    sensors' floor of the machine with the effects S; ``offsets_with(S, channels, factor)``:
    the channels' means with the smoothing window scaled (offsets.stable).  The result's keys
    starting with ``_`` are for the caller (identify: the window checks), not the report."""
    rng = np.random.default_rng(st.seed)
    sel = Selector(D, st)
    full = D.stats_for(np.ones(D.nblocks))
    folds = cv_folds(D, st.folds)
    ratio0 = neff_ratio(D, [], np.zeros(0))
    table = candidate_table(D, sel, full, folds, st)
    S, trace, ratio = select(D, sel, full, folds, ratio0)
    theta = D.solve(S, full)[0]
    S, theta, sigma, inclusion, not_kept = bootstrap(D, sel, S, theta, full, ratio, st, rng)
    confounded = confounding(D, S, table, st)
    white, structure, offset_of, structured = judge_channels(D, sig, sel, S, theta, table, full, ratio, folds, st,
                                                             floor_with, offsets_with)
    physics_unexplained = [c for c in structured if not c.startswith("imu")]
    imu_unexplained = [c for c in structured if c.startswith("imu")]
    warp = wheel_load_warp(D, sig, model, S, st)
    warped = warp is not None and warp["significant"]
    # the diagonal load warp is physics unexplained, but no channel: it counts with the channels
    # for the effects and the outcome, and is reported on its own
    physics = physics_unexplained + ["wheel_loads"] * warped
    before, after, norm_b, norm_a = held_out_errors(D, S, theta)
    found, withheld = reported_effects(D, S, theta, sigma, inclusion, physics, imu_unexplained)
    outcome = outcome_of(found, confounded, physics, imu_unexplained)
    if outcome == "confounded":
        found += confounded_rivals(D, found, confounded, table, inclusion)
    rejected = rejections(table, found, withheld, structured, inclusion, not_kept, st, sel.m)
    unexplained = [remaining_structure(D, sig, S, theta, c) for c in physics_unexplained + imu_unexplained]
    for u in unexplained:
        with_offset_and_wheels(D, sig, model, u, offset_of[u["channel"]])
    if warped:
        unexplained.append({"channel": "wheel_loads", "warp": warp,
                            "wheels": {"pattern": "diagonal", "wheels": warp["light"], "evidence": "sliding_friction"}})
    with_halves_and_limits(D, S, table, found + withheld)
    return {"outcome": outcome, "effects": found, "withheld": withheld, "confounded": confounded,
            "rejected": rejected, "unexplained": unexplained,
            "rmse_before": before, "rmse_after": after, "normalised_before": norm_b, "normalised_after": norm_a,
            "candidates": table, "inclusion": inclusion, "whiteness_p": white, "structure": structure,
            "unexplained_channels": physics + imu_unexplained, "holdout": hold, "offsets": offset_of,
            "selected_path": [e for e, _ in trace], "scales": D.scale, "noise_floor": D.floor,
            "left_out": unusable(model, sig.geom), "_design": D, "_theta": theta, "_S": S}


def candidate_table(D: Design, sel: Selector, full, folds, st: Settings) -> dict:
    """{candidate: its row}: each effect alone against the nominal model — ΔBIC_eff, p, CV gain,
    the share it explains, its values and σ, its channels' agreement, its detection limit."""
    table = {}
    for e, cand in D.cands.items():
        row = {"id": e, "measurement": cand.effect.measurement, "excited": cand.excited, "note": cand.note}
        if cand.excited:
            th, _ = D.solve([e], full)
            ratio = neff_ratio(D, [e], th)
            ev = sel.evaluate([], e, full, ratio, folds)
            idx = touched(D, e)
            row.update(dbic=ev["dbic"], p=ev["p"], cv_gain=ev["cv"],
                       explained=float(1 - np.sum(ev["sse1"][idx]) / np.sum(ev["sse0"][idx])),
                       values=model_values(D, cand, ev["theta"]), in_bounds=ev["bounds"],
                       se={p.name: float(x) for p, x in zip(cand.effect.params, ev["se"])},
                       consistency_p=ev["consistency"]["p"],
                       explains=[D.names[i] for i in idx if ev["sse1"][i] < (1 - st.min_explained) * ev["sse0"][i]],
                       per_channel={c: model_values(D, cand, np.array(v))
                                    for c, v in ev["consistency"]["per_channel"].items()},
                       detection_limit=detection_limit(D, sel, cand, ev, full, ratio))
        table[e] = row
    return table


def confounding(D: Design, S, table: dict, st: Settings) -> list:
    """[{effects: [selected, rival], correlation, separate_by}]: the candidates whose regressors
    correlate with a selected effect's (|r| > confound_r) and which alone explain nearly as
    much (ΔBIC_eff within confound_bic)."""
    confounded = []
    stacked = {}
    for e in S:
        for f in D.cands:
            if f == e or f in S or not D.cands[f].excited:
                continue
            # (the correlation only where the candidate table makes f a rival: it costs a pass over the data)
            if not (e in table and f in table and table[f].get("dbic", -1e9) > st.bic_min
                    and table[e]["dbic"] - table[f]["dbic"] < st.confound_bic):
                continue
            r = column_corr(D, D.cands[e].cols, D.cands[f].cols, stacked)
            if abs(r) > st.confound_r:
                confounded.append({"effects": [e, f], "correlation": r,
                                   "separate_by": separating_manoeuvre(e, f)})
    return confounded


def column_corr(D: Design, ca, cb, stacked=None):
    """Correlation of the regressor columns (summed) of two candidates on the training
    samples, all channels stacked (``stacked``: a dict remembering each candidate's column)."""
    stacked = {} if stacked is None else stacked
    for cols in (ca, cb):
        if tuple(cols) not in stacked:
            stacked[tuple(cols)] = np.concatenate([D.X[c][:, cols].sum(axis=1)[D.M[c] & D.train] for c in D.names])
    xa, xb = stacked[tuple(ca)], stacked[tuple(cb)]
    if np.std(xa) == 0 or np.std(xb) == 0:
        return 0.0
    return float(np.dot(xa, xb) / math.sqrt(np.dot(xa, xa) * np.dot(xb, xb)))


def judge_channels(D: Design, sig, sel: Selector, S, theta, table: dict, full, ratio, folds, st: Settings,
                   floor_with=None, offsets_with=None):
    """(whiteness p, AR structure, offsets, structured channels) of what remains after the
    effects S: a channel is structured when it is not white and predictable above the sensors'
    floor, far above that floor, offset from zero, or explained by a look-alike."""
    white, structure, rms_of, robust_of = whiteness(D, sig, S, theta)
    a = st.white_alpha / max(len(D.names), 1)
    # the floor of the machine with the selected effects (never below the model's own)
    extra = floor_with(S, theta) if (floor_with and S) else {}
    floor = {c: max(D.floor.get(c, 0.0), extra.get(c, 0.0)) for c in D.names}
    # structured: not white, predictable, and the predictable part above the sensors' floor
    structured = [c for c in D.names if white[c] < a and structure[c] > st.structure_min
                  and math.sqrt(structure[c]) * rms_of[c] > floor[c]]
    # or far above what the sensors' noise leaves (a residual need not be predictable to be real:
    # a sensor gain error follows the torque's own spikes)
    structured += [c for c in D.names if c not in structured and floor[c] > 0
                   and robust_of[c] > st.excess_max * floor[c]]
    offset_of = channel_offsets(D, sig, S, theta, floor, structured, st, offsets_with)
    structured += [c for c in D.names if c not in structured and offset_of[c]["significant"]]
    look_alikes(D, sel, S, table, full, ratio, folds, st, structured)
    return white, structure, offset_of, structured


def whiteness(D: Design, sig, S, theta):
    """Per channel (training + held-out) of the residual after S: the Ljung–Box p-value and the
    AR structure of it decimated by the smoothing window, its RMS and robust scale (MAD)."""
    dec = sg_window(sig.dt, sig.opts)
    white, structure, rms_of, robust_of = {}, {}, {}, {}
    for c in D.names:
        m = D.M[c] & (D.train | D.test)
        r = D.residual(S, theta, c, m)
        _, p, _ = ljung_box(r, dec)
        white[c] = p
        structure[c] = ar_structure(r, dec)
        rms_of[c] = float(np.sqrt(np.mean(r ** 2))) * D.scale[c] if len(r) else 0.0
        # robust scale (MAD): a few spikes where the smoothing cannot follow a kink of the manoeuvre
        # are no missing effect
        robust_of[c] = 1.4826 * float(np.median(np.abs(r - np.median(r)))) * D.scale[c] if len(r) else 0.0
    return white, structure, rms_of, robust_of


WHEEL_CHANNELS = ("traction", "lateral", "rolling")


def wheel_load_warp(D: Design, sig, model, S, st: Settings) -> dict | None:
    """offsets.diagonal_loads on the fit and test samples, when no selected effect acts on the
    wheel channels (an effect's own channels keep what its estimate leaves, as for the offsets):
    a soft or smaller tyre's diagonal, which no channel sums show."""
    acted_on = {D.names[i] for e in S for i in touched(D, e)}
    if acted_on & set(WHEEL_CHANNELS) or not set(WHEEL_CHANNELS) & set(D.names):
        return None
    return offsets.diagonal_loads(sig, D.train | D.test, list(model.drive.wheels), len(D.names), st.white_alpha)


def channel_offsets(D: Design, sig, S, theta, floor: dict, structured: list, st: Settings, offsets_with=None) -> dict:
    """{channel: offsets.offset}: a mean its standard error and the floor say is there (a
    constant offset: offsets.py), judged where no selected effect acts (an effect's own channels
    keep the offset its estimate leaves, which the systematic checks — halves, window — measure)
    and stable under a changed smoothing window (offsets.stable)."""
    offset_of = {}
    for c in D.names:
        m = D.M[c] & (D.train | D.test)
        offset_of[c] = offsets.offset(D.residual(S, theta, c, m) * D.scale[c], sig.t[m], floor[c],
                                      len(D.names), st.white_alpha)
    acted_on = {D.names[i] for e in S for i in touched(D, e)}
    for c in acted_on:
        offset_of[c]["significant"] = False
    offsets.stable(offset_of, [c for c in D.names if c not in structured], lambda f, cs: offsets_with(S, cs, f)
                   if offsets_with else {})
    return offset_of


def look_alikes(D: Design, sel: Selector, S, table: dict, full, ratio, folds, st: Settings, structured: list) -> None:
    """A look-alike: a library effect that explains a channel significantly but with a value its
    other channels contradict is evidence of something the library lacks, on the channels it
    explains (added to `structured`; judged against the final model: with an effect found, the
    others no longer look like it)."""
    for e, row in table.items():
        if e in S or not row.get("excited") or row.get("consistency_p", 1.0) > st.consistency_alpha:
            continue
        ev = sel.evaluate(S, e, full, ratio, folds) if S else None
        if ev is not None:
            if ev["consistency"]["p"] > st.consistency_alpha:
                continue
            idx = touched(D, e)
            row = {"dbic": ev["dbic"], "p": ev["p"], "explained": ev["explained"],
                   "explains": [D.names[i] for i in idx if ev["sse1"][i] < (1 - st.min_explained) * ev["sse0"][i]]}
        if row["dbic"] > st.bic_min and row["p"] < st.alpha / sel.m and row["explained"] > st.min_explained:
            structured += [c for c in row["explains"] if c not in structured and c in D.names]


def held_out_errors(D: Design, S, theta):
    """(RMS before, after, both normalised by the measured quantity's RMS) per channel on the
    held-out window: the model without and with the effects S."""
    before, after, norm_b, norm_a = {}, {}, {}, {}
    for c in D.names:
        m = D.M[c] & D.test
        if not m.any():
            continue
        r0 = D.residual([], np.zeros(0), c, m) * D.scale[c]
        r1 = D.residual(S, theta, c, m) * D.scale[c]
        ref = D.chans[c].reference[m]
        rr = max(float(np.sqrt(np.mean(ref ** 2))), 1e-300)
        before[c], after[c] = float(np.sqrt(np.mean(r0 ** 2))), float(np.sqrt(np.mean(r1 ** 2)))
        norm_b[c], norm_a[c] = before[c] / rr, after[c] / rr
    return before, after, norm_b, norm_a


def reported_effects(D: Design, S, theta, sigma, inclusion: dict, physics_unexplained, imu_unexplained):
    """(found, withheld): an entry per selected effect with its values, σ and channels; withheld
    when its channels stay structured (a measurement effect: also on an unexplained IMU axis)."""
    pars = D.params(S, theta)
    sig_p = D.params(S, sigma) if len(sigma) == len(theta) else {e: np.full(len(pars[e]), np.nan) for e in S}
    found = []
    withheld = []
    for e in S:
        cand = D.cands[e]
        chs = {D.names[i] for i in touched(D, e)}
        vals = model_values(D, cand, pars[e])
        entry = {"id": e, "parameters": vals,
                 "uncertainty": {p.name: float(s) for p, s in zip(cand.effect.params, sig_p[e])},
                 "measurement": cand.effect.measurement, "inclusion": inclusion[e], "channels": sorted(chs),
                 **options_of(cand, e)}
        if chs & set(physics_unexplained) or (cand.effect.measurement and chs & set(imu_unexplained)):
            withheld.append(entry)
        else:
            found.append(entry)
    return found, withheld


def outcome_of(found: list, confounded: list, physics_unexplained, imu_unexplained) -> str:
    """The outcome before the evidence (evidence.conclude may still make it data_quality,
    sensor_artifact or inconclusive)."""
    if physics_unexplained or (imu_unexplained and not any(x["measurement"] for x in found)):
        return "unexplained"
    if confounded:
        return "confounded"
    if any(not x["measurement"] for x in found):
        return "effect_found"
    if found:
        return "sensor_artifact"
    return "no_significant_effect"


def confounded_rivals(D: Design, found: list, confounded: list, table: dict, inclusion: dict) -> list:
    """The data cannot tell a confounded pair apart: the rival of each, with its own fit (its row
    of the candidate table), unless already reported."""
    out = []
    for c in confounded:
        f = c["effects"][1]
        if all(x["id"] != f for x in found + out):
            row = table[f]
            out.append({"id": f, "parameters": row["values"], "uncertainty": row["se"],
                        "measurement": D.cands[f].effect.measurement, "inclusion": inclusion[f],
                        "channels": sorted(D.names[i] for i in touched(D, f)), "confounded_with": c["effects"][0],
                        **options_of(D.cands[f], f)})
    return out


def rejections(table: dict, found: list, withheld: list, structured: list, inclusion: dict, not_kept: list,
               st: Settings, m: int) -> list:
    """[{id, reason}] of what was tried and not taken: dropped by the bootstrap, rejected by the
    selection (explain.rejection_reason), withheld (its channels stay structured)."""
    chosen = {x["id"] for x in found} | {x["id"] for x in withheld}
    rejected = [{"id": e, "reason": (f"selected, but only in {100 * inclusion[e]:.0f} % of the bootstrap "
                                     f"replicates (< {100 * st.inclusion_min:.0f} %)")
                 if e in not_kept else rejection_reason(row, st, m)}
                for e, row in table.items() if e not in chosen]
    for x in withheld:
        rejected.append({"id": x["id"], "reason": "its channels stay structured after it is added: "
                                                    + ", ".join(sorted(set(x["channels"]) & set(structured)))})
    return rejected


def with_offset_and_wheels(D: Design, sig, model, u: dict, off: dict) -> None:
    """What remains in an unexplained channel (explain.remaining_structure, `u`), completed with
    its offset when significant and, on the wheel channels, the wheel whose own offset (its slip
    where it grips) the per-wheel effects did not explain, or whose contact height stands out."""
    if off["significant"]:
        u["offset"] = {k: off[k] for k in ("mean", "se", "floor", "window_means") if k in off}
    if u["channel"] in ("traction", "rolling") and "rolling" in D.names:
        u["by_wheel"] = offsets.by_wheel(sig, D.M["rolling"] & (D.train | D.test), list(model.drive.wheels))
        w = offsets.wheel_pattern(u["by_wheel"], sig.geom.left, sig.geom.front)
        if w:
            u["wheels"] = w
    if u["channel"] in ("traction", "lateral", "rolling", "contact_height") and "contact_height" in D.names:
        # each wheel's contact height: a chassis leaning along a diagonal (one tyre smaller or softer)
        u["by_wheel_height"] = offsets.by_wheel_height(
            sig, D.M["contact_height"] & (D.train | D.test), list(model.drive.wheels), model.contact.stiffness)
        w = offsets.wheel_pattern(u["by_wheel_height"], sig.geom.left, sig.geom.front, offsets.HEIGHT_MIN)
        if w and "wheels" not in u:      # the lowest: its nominal point below the ground (a smaller or softer tyre)
            low = min(w["wheels"], key=lambda x: u["by_wheel_height"][x]["mean"])
            u["wheels"] = {**w, "evidence": "contact_height", "lowest": low}
