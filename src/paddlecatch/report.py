"""Human-readable text of a run's summary (for the command line)."""

from __future__ import annotations

from pathlib import Path


def _vec(v) -> str:
    return "(" + ", ".join(f"{x:+.3f}" for x in v) + ")"


def format_summary(s: dict, out: Path | None = None) -> str:
    """A short multi-line summary of ``summary.json`` contents."""
    lines = [f"scenario    {s['scenario']}" + (f" (seed {s['seed']})" if s["seed"] is not None else "")
             + f"   robot {s['robot']}   after {s['after']}"]
    outcome = s["outcome"]
    if outcome == "caught":
        n = s.get("contacts", 1)
        outcome += " after 1 contact (no bounce)" if n == 1 else f" after {n} contacts ({s['bounces']} bounces)"
    outcome += f": {s['reason']}" if s["reason"] else ""
    lines.append(f"outcome     {outcome}")
    it = s["intercept"]
    if it:
        lines.append(f"intercept   t = {it['t']:.3f} s at {_vec(it['p'])} m, ball v {_vec(it['v'])} m/s")
        lines.append(f"            {it['face']} face, normal {_vec(it['normal'])}, slowdown "
                     f"{it['slowdown']:.2f} s, condition number {it['condition_number']:.2f}")
        if it.get("match", 1.0) < 1.0:
            lines.append(f"            partial match within the limits: the paddle meets the ball at "
                         f"{100 * it['match']:.0f} % of its velocity, leaving "
                         f"{it['planned_mismatch']:.2f} m/s (it will bounce)")
    replans = s.get("replans") or []
    if replans:
        made = sum(r["outcome"] == "planned" for r in replans)
        lines.append(f"replans     {len(replans)} after separations ({made} found an intercept)")
    fc = s["first_contact_t"]
    if fc is not None:
        m = s["contact_velocity_mismatch"]
        lines.append(f"contact     first at t = {fc:.3f} s, mismatch {m['total']:.4f} m/s "
                     f"(normal {m['normal']:.4f}), offset {1e3 * s['contact_offset']:.1f} mm, "
                     f"bounces {s['bounces']}")
    if s["rest_t"] is not None:
        lines.append(f"rest        ball at rest from t = {s['rest_t']:.3f} s; arm stopped at "
                     f"t = {s['arm_stopped_t']:.3f} s")
    priority = "real-time priority" if s.get("planning_realtime") else "normal priority"
    lines.append(f"planning    {s['planning_ms']:.1f} ms ({priority})")
    sensing = s.get("sensing")
    if sensing:
        err = sensing["estimation_error_at_intercept"]
        err_text = ("" if err is None else
                    f"; estimate at the intercept off by {err['p'] * 1e3:.1f} mm, "
                    f"{err['v']:.3f} m/s")
        first = sensing["first_plan_t"]
        lines.append(f"sensing     camera: {sensing['frames']} frames ({sensing['frames_gated']} "
                     f"gated), {sensing['plans']} plans ({sensing['plans_adopted']} adopted"
                     + (f", the first at t = {first:.3f} s" if first is not None else "")
                     + f"){err_text}")
    bound = s.get("physics_bound")
    if bound:
        lines.append(f"physics     {_bound_text(bound)}")
    usage = "   ".join(f"{k} {v['ratio']:.2f}x ({v['joint'][-6:]})" for k, v in s["limits"].items())
    lines.append(f"limits      vs Franka: {usage}")
    if out is not None:
        lines.append(f"files       {out}/")
    return "\n".join(lines)


def _bound_text(b: dict) -> str:
    """``summary.json``'s ``physics_bound`` in words."""
    ms = f" ({1e3 * b['elapsed_s']:.0f} ms)"
    if b["best_normal_speed_m_s"] is None:
        return f"no motion within Franka's limits reaches the ball: {b['reason']}{ms}"
    limits, allows = b["thresholds_m_s"], b["allows"]
    verdict = ("a catch in one contact" if allows["one_contact"] else
               "a catch after a bounce" if allows["catch_again"] else
               f"more than the {limits['catch_again']:.1f} m/s a bounce may leave")
    return (f"within Franka's limits the least relative normal speed at contact is "
            f"{b['best_normal_speed_m_s']:.2f} m/s (of {b['full_normal_speed_m_s']:.2f}, "
            f"t = {b['t_contact_s']:.3f} s): {verdict}{ms}")


def _t(value) -> str:
    return "-" if value is None else f"{value:.3f} s"


def format_crosscheck(r: dict) -> str:
    """The program's outcome next to MuJoCo's (a ``CrosscheckResult.as_dict()``)."""
    def count(v) -> str:
        return "-" if v is None else str(v)

    rows = [("outcome", r["program_outcome"], r["outcome"]),
            ("first contact", _t(r["program_first_contact_t"]), _t(r["first_contact_t"])),
            ("contacts", count(r["program_contacts"]), count(r["contacts"])),
            ("bounces", count(r["program_bounces"]), count(r["bounces"]))]
    lines = [f"{'':<16}{'program':<14}MuJoCo"]
    lines += [f"{name:<16}{a:<14}{b}" for name, a, b in rows]
    if r["reason"]:
        lines.append(f"MuJoCo reason   {r['reason']}")
    body = f" ({r['penetration_body']})" if r["penetration_body"] else ""
    pair = f" ({' / '.join(r['self_pair'])})" if r["max_self_penetration"] > 0 else ""
    paddle = r.get("max_paddle_penetration", 0.0)
    ppair = f" ({' / '.join(r['paddle_pair'])})" if paddle > 0 else ""
    lines.append(f"penetration     ball into robot {1e3 * r['max_ball_penetration']:.1f} mm{body}, "
                 f"paddle side into the arm {1e3 * paddle:.1f} mm{ppair}, "
                 f"arm self {1e3 * r['max_self_penetration']:.1f} mm{pair}")
    lines.append(f"lowest point    {1e3 * r['min_robot_height']:.1f} mm above the floor "
                 f"({r['lowest_body']})")
    cls = f"{r['program_class']} / {r['mujoco_class']}"
    lines.append(f"{'AGREE' if r['agrees'] else 'DISAGREE'}           {cls}   "
                 f"({1e3 * r['wall_s']:.0f} ms)")
    return "\n".join(lines)
