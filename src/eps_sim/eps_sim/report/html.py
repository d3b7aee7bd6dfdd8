"""report.html: one self-contained page (PNGs next to it) from the report.json data."""
from __future__ import annotations

import html as _html
from typing import Any, Iterable, Sequence

from .seed000 import FIG1_TEXT_EN, FIG1_TEXT_ZH

CSS = """body{font-family:sans-serif;max-width:1000px;margin:2em auto;color:#222;line-height:1.4}
table{border-collapse:collapse;margin:.6em 0}td,th{border:1px solid #ccc;padding:3px 8px;text-align:right}
th{background:#f2f2f2}td.l,th.l{text-align:left}.v{font-weight:bold}.holds{color:#1a7f37}
.weak{color:#9a6700}.fails{color:#cf222e}blockquote{color:#555;border-left:3px solid #ddd;margin:.5em 0;
padding-left:1em}img{max-width:100%;border:1px solid #eee}code{background:#f6f8fa;padding:0 3px}
:lang(zh){font-family:"Noto Sans CJK SC","Source Han Sans SC","PingFang SC","Hiragino Sans GB","Microsoft YaHei",
"WenQuanYi Micro Hei",sans-serif}"""
#: the seed's quotations are Simplified Chinese: marked so, a browser picks a CJK font of the stack above
ZH = "<span lang='zh-Hans'>{}</span>"


def e(value: Any) -> str:
    return _html.escape(str(value))


def num(value: Any, fmt: str = ".4g") -> str:
    return "–" if value is None else format(value, fmt)


def verdict_class(verdict: str) -> str:
    if verdict.startswith("holds, but") or verdict == "mixed":
        return "weak"
    return "holds" if verdict.startswith("holds") else "fails"


def table(header: Sequence[str], rows: Iterable[Sequence[str]], left: int = 1) -> str:
    """Cells are HTML already; the first ``left`` columns are left-aligned."""
    head = "".join(f"<th class='l'>{h}</th>" if i < left else f"<th>{h}</th>" for i, h in enumerate(header))
    body = "".join("<tr>" + "".join(f"<td class='l'>{c}</td>" if i < left else f"<td>{c}</td>"
                                    for i, c in enumerate(row)) + "</tr>" for row in rows)
    return f"<table><tr>{head}</tr>{body}</table>"


def _runs(doc: dict[str, Any]) -> str:
    rows = [(e(name), e(r["source_kind"]), num(r["steps"], "d") if r["steps"] is not None else "–",
             num(r["dt_s"] * 1e3, "g"), num(r["wall_s"], ".1f"), num(r["us_per_step"], ".0f"),
             num(r.get("max_abs_diff_to_batch"), ".1e"), num(r.get("attempts"), "d"), f"<code>{e(r['path'])}</code>")
            for name, r in doc["runs"].items()]
    return (table(["run", "source", "steps", "dt [ms]", "wall [s]", "µs/step", "max |bag − batch|", "attempts",
                   "recording"], rows)
            + "<p>Each bag is checked against the batch engine run of the same scenario (equal bit for bit "
              "except roll and yaw, which pass through the odometry quaternion); a run that fails the check "
              "is repeated on another ROS domain.</p>")


def _summary(doc: dict[str, Any]) -> str:
    f1 = doc["fig1"]
    rows = [("Fig. 1", "yaw-rate gain rises to a peak near 55 m/s, then falls; max 10.6 1/s",
             f"<span class='v {verdict_class(f1['verdict'])}'>{e(f1['verdict'])}</span>")]
    for c in doc["claims"]:
        rows.append((f"Fig. {c['figure']}", e(c["claim"]),
                     f"<span class='v {verdict_class(c['verdict'])}'>{e(c['verdict'])}</span> "
                     f"(steady {(c['ratio_steady_3dof_to_2dof'] - 1) * 100:+.1f} %, "
                     f"peak {(c['ratio_peak_3dof_to_2dof'] - 1) * 100:+.1f} %)"))
    return table(["figure", "claim of seed 000", "verdict in eps_sim (3-DOF vs 2-DOF)"], rows, left=3)


def _fig1(doc: dict[str, Any]) -> str:
    f1 = doc["fig1"]
    a = f1["analytic"]
    rows = [(num(p["speed_mps"], ".2f"), num(p["yaw_rate_gain_road_wheel_1_s"], ".5f"), num(p["eq20_1_s"], ".5f"),
             num(p["relative_error"], ".1e"), num(p["lateral_acceleration_mps2"], ".2f")) for p in f1["points_2dof"]]
    parts = [f"<h2 id='fig1'>Fig. 1 — yaw-rate gain vs speed</h2><img src='{e(f1['png'])}' alt='Fig. 1'>",
             f"<blockquote>{ZH.format(e(FIG1_TEXT_ZH))}<br><i>{e(FIG1_TEXT_EN)}</i></blockquote>",
             f"<p>Eq. 18–20: l = {a['wheelbase_m']:.2f} m, k_us = {a['understeer_gradient_rad_per_mps2']:.6f} "
             f"rad/(m/s²) = {a['understeer_gradient_deg_per_g']:.5f} deg/g; peak of u/(l + k_us u²) at "
             f"u* = √(l/k_us) = <b>{a['peak_speed_mps']:.2f} m/s</b>, gain 1/(2√(l·k_us)) = "
             f"<b>{a['peak_gain_1_s']:.2f} 1/s</b>.</p>",
             f"<p>Simulated points: one {'recorded' if doc['engine'] == 'ros' else 'batch'} run of the 2-DOF bicycle at a constant steering-wheel angle with a "
             "stepped speed table (dt = 10 ms; the linear models are discretised exactly, so a steady state does "
             "not depend on dt); each point is the mean of the last 0.5 s of a plateau, r/δ with δ the recorded "
             "road-wheel angle.</p>",
             table(["u [m/s]", "r/δ recorded [1/s]", "eq. 20 [1/s]", "rel. error", "a_y [m/s²]"], rows),
             f"<p>Largest deviation from eq. 20: {f1['max_abs_relative_error_2dof']:.1e}.</p>"]
    if f1.get("points_3dof"):
        rows3 = [(num(p["speed_mps"], ".2f"), num(p["yaw_rate_gain_road_wheel_1_s"], ".5f"), num(p["model_1_s"], ".5f"),
                  num(p["relative_error"], ".1e")) for p in f1["points_3dof"]]
        parts += ["<p>3-DOF companion run (same input; its steady state from A x = −B of the linear 3-DOF model, "
                  "whose roll steer and roll camber add understeer):</p>",
                  table(["u [m/s]", "r/δ recorded [1/s]", "3-DOF steady state [1/s]", "rel. error"], rows3)]
    ug = f1.get("understeer_gradient_from_sweep")
    if ug:
        parts.append(f"<p>ISO 4138 constant steer angle across the plateaus: understeer gradient "
                     f"{ug['deg_per_g']:.5f} deg/g (eq. 18: {a['understeer_gradient_deg_per_g']:.5f}).</p>")
    parts.append(f"<p class='v {verdict_class(f1['verdict'])}'>Verdict: {e(f1['verdict'])}.</p><p>{e(f1['explanation'])}</p>")
    return "\n".join(parts)


def _claim(c: dict[str, Any]) -> str:
    u = c["unit"]
    rows = [("steady state (last 0.5 s)", num(c["steady_2dof"]), num(c["steady_3dof"]),
             num(c["ratio_steady_3dof_to_2dof"], ".3f")),
            ("peak |value|", num(c["peak_abs_2dof"]), num(c["peak_abs_3dof"]), num(c["ratio_peak_3dof_to_2dof"], ".3f")),
            ("steady |value| per steady |a_y|", "", "", num(c["ratio_per_ay_3dof_to_2dof"], ".3f"))]
    reading = f"<p><i>{e(c['reading'])}</i></p>" if c.get("reading") else ""
    return "\n".join([
        f"<h2 id='fig{c['figure']}'>Fig. {c['figure']} — {e(c['quantity'])}</h2>",
        f"<img src='{e(c['png'])}' alt='Fig. {c['figure']}'>",
        f"<blockquote>{ZH.format(e(c['claim_zh']))}<br><i>{e(c['claim'])}</i></blockquote>", reading,
        table(["", f"2-DOF [{e(u)}]", f"3-DOF [{e(u)}]", "3-DOF / 2-DOF (magnitudes)"], rows),
        f"<p class='v {verdict_class(c['verdict'])}'>Verdict: {e(c['verdict'])}.</p><p>{e(c['explanation'])}</p>"])


def _step_table(doc: dict[str, Any]) -> str:
    rows = []
    for name, m in doc["step_metrics"].items():
        yr, ay = m["yaw_rate"], m["lateral_acceleration"]
        rows.append((e(name), num(yr["response_time_s"], ".3f"), num(yr["peak_response_time_s"], ".3f"),
                     num(yr["overshoot_percent"], ".1f"), num(yr["gain_1_s"], ".4f"), num(ay["response_time_s"], ".3f"),
                     num(ay["overshoot_percent"], ".1f"), num(ay["gain_mps2_per_rad"], ".3f")))
    return ("<h2>ISO 7401 step metrics of the two runs</h2>"
            + table(["run", "r: T90 [s]", "r: T_peak [s]", "r: overshoot [%]", "r gain [1/s per rad SWA]",
                     "a_y: T90 [s]", "a_y: overshoot [%]", "a_y gain [m/s² per rad SWA]"], rows)
            + "<p>t = 0 where the steering-wheel angle reaches 50 % of its final value (ISO 7401).</p>")


def _sensitivity(doc: dict[str, Any]) -> str:
    sens = doc.get("sensitivity") or []
    if not sens:
        return ""
    figs = [c["figure"] for c in doc["claims"]]
    rows = [[e(s["variant"])] + [f"{(s['ratios'][str(f)] - 1) * 100:+.1f} % ({e(s['verdicts'][str(f)])})" for f in figs]
            for s in sens]
    return ("<h2>How much the verdicts owe to chosen values</h2><p>Seed 000 gives no roll-steer or roll-camber "
            "coefficients; the vehicle file's values are chosen. Steady-state change 3-DOF vs 2-DOF of each "
            "figure's quantity with them zeroed (batch engine, same step input; not from bags):</p>"
            + table(["roll kinematics"] + [f"Fig. {f}" for f in figs], rows))


NOTES = """<h2>Notes</h2><ul>
<li>Seed 000 gives neither the speed nor the steering input of Figs. 2–8; both runs here are a 0.4 rad
steering-wheel step at 80 km/h through the same column EPS (angle-controlled steering robot), so the
road-wheel angles differ slightly between the models (the steering-axis moment differs).</li>
<li>The 3-DOF model follows the seed's eq. 21 (no −m_s h'φ̈ term, docs/MODEL.md §3.2): steady states are
unaffected, the roll-mode damping is under-predicted about 2×, which shows in the peaks.</li>
<li>Sign conventions are ISO 8855 (left turn positive). Lateral velocity and sideslip are negative (nose-in)
at this speed in both models; the claims are judged on magnitudes.</li>
<li>"Holds" needs both the steady-state and the peak magnitude to move in the claimed direction by more
than 1 %; "but not much" flags a steady-state change below 25 %, since the paper says "much stronger" (远强于).</li>
</ul>"""


def render(doc: dict[str, Any]) -> str:
    """The whole page."""
    mode = "quick" if doc["quick"] else "full"
    source = ("recorded bags (every node its own ROS 2 process, lockstep, recorder)" if doc["engine"] == "ros"
              else "the batch engine (no ROS; the same numbers as the bags bit for bit)")
    parts = [f"<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'><title>{e(doc['title'])}</title>"
             f"<style>{CSS}</style></head><body>",
             f"<h1>{e(doc['title'])}</h1>",
             f"<p>Every figure below comes from {source}, {mode} mode, {doc['wall_time_s']:.0f} s wall time.</p>",
             "<h2>Verdicts</h2>", _summary(doc), "<h2>Runs</h2>", _runs(doc), _fig1(doc)]
    parts += [_claim(c) for c in doc["claims"]]
    parts += [_step_table(doc), _sensitivity(doc), NOTES, "</body></html>"]
    return "\n".join(parts)
