"""Steer and plan with mudpen from Python: the paper's propulsion study and a wreck crossing.

    pip install ./crates/mudpen-py matplotlib && python examples/python/steer_and_plan.py [OUT_DIR]

Writes OUT_DIR/steer_and_plan.png (default: out/). Depths point down, as ζ and TVD do in the
report's figures.
"""
import sys
from pathlib import Path
import matplotlib.pyplot as plt
import mudpen

here = Path(__file__).resolve().parent.parent  # examples/
base = mudpen.Scenario.from_toml(here / "paper-baseline-calibrated.toml")
fig, (traj, speed, angle, profile) = plt.subplots(1, 4, figsize=(18, 4))
for f in [2500.0, 3000.0, 3500.0]:  # IV.D: trajectory, speeds and rotation vs propulsion
    d = base.to_dict()
    d["stage"]["propulsion_n"] = f
    r = mudpen.run_stage(mudpen.Scenario.from_dict(d, base_dir=base.base_dir))
    t, t_slide = r.trajectory, r.summary["t_translation_stop_s"] or r.summary["t_end_s"]
    traj.plot(100 * t["xi_m"], 100 * t["zeta_m"], label=f"{f:.0f} N")
    speed.plot(t["t_s"], t["v_xi_m_s"], label=f"{f:.0f} N, ξ")
    speed.plot(t["t_s"], t["v_zeta_m_s"], "--", label=f"{f:.0f} N, ζ")
    angle.plot(t["t_s"], t["theta_deg"], label=f"{f:.0f} N")
traj.invert_yaxis()  # ζ points down, into the seabed
traj.set(xlabel="ξ (cm)", ylabel="ζ (cm, down)", title="Trajectory (Fig. 9)")
speed.set(xlabel="t (s)", ylabel="speed (m/s)", title="Speeds (Fig. 10)", xlim=(0, 1.5 * t_slide))
angle.set(xlabel="t (s)", ylabel="deflection (deg)", title="Rotation angle (Fig. 11)")
plan = mudpen.plan(here / "wreck-box-22m.toml")  # a crossing under a 22 m hull
s, hull = plan.survey, plan.hull
profile.plot(s["north"], s["tvd"], label="planned bore")
profile.plot(hull["north_m"], hull["bottom_tvd_m"], "k", label="hull bottom")
profile.invert_yaxis()
stages = len(next(iter(plan.schedule.values())))
profile.set(xlabel="north (m)", ylabel="TVD (m, down)", title=f"Plan: {stages} stages")
for ax in (traj, speed, angle, profile):
    ax.legend(fontsize=7)
fig.tight_layout()
out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path("out")
out.mkdir(parents=True, exist_ok=True)
fig.savefig(out / "steer_and_plan.png", dpi=120)
print(f"wrote {out / 'steer_and_plan.png'}; {plan.report['reason']}")
