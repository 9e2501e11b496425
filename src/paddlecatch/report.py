"""Human-readable text of a run's summary (for the command line)."""

from __future__ import annotations

from pathlib import Path


def _vec(v) -> str:
    return "(" + ", ".join(f"{x:+.3f}" for x in v) + ")"


def format_summary(s: dict, out: Path | None = None) -> str:
    """A short multi-line summary of ``summary.json`` contents."""
    lines = [f"scenario    {s['scenario']}" + (f" (seed {s['seed']})" if s["seed"] is not None else "")
             + f"   robot {s['robot']}   after {s['after']}"]
    outcome = s["outcome"] + (f": {s['reason']}" if s["reason"] else "")
    lines.append(f"outcome     {outcome}")
    it = s["intercept"]
    if it:
        lines.append(f"intercept   t = {it['t']:.3f} s at {_vec(it['p'])} m, ball v {_vec(it['v'])} m/s")
        lines.append(f"            {it['face']} face, normal {_vec(it['normal'])}, slowdown "
                     f"{it['slowdown']:.2f} s, condition number {it['condition_number']:.2f}")
    fc = s["first_contact_t"]
    if fc is not None:
        m = s["contact_velocity_mismatch"]
        lines.append(f"contact     first at t = {fc:.3f} s, mismatch {m['total']:.4f} m/s "
                     f"(normal {m['normal']:.4f}), offset {1e3 * s['contact_offset']:.1f} mm, "
                     f"bounces {s['bounces']}")
    if s["rest_t"] is not None:
        lines.append(f"rest        ball at rest from t = {s['rest_t']:.3f} s; arm stopped at "
                     f"t = {s['arm_stopped_t']:.3f} s")
    lines.append(f"planning    {s['planning_ms']:.1f} ms")
    usage = "   ".join(f"{k} {v['ratio']:.2f}x ({v['joint'][-6:]})" for k, v in s["limits"].items())
    lines.append(f"limits      vs Franka: {usage}")
    if out is not None:
        lines.append(f"files       {out}/")
    return "\n".join(lines)
