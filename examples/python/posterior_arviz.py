"""The shipped posterior of the constants in ArviZ: a trace plot and a forest plot.

    pip install './crates/mudpen-py[arviz]' && python examples/python/posterior_arviz.py [OUT_DIR]

Reads data/posterior.csv (one walker of data/posterior.toml, every 105th post-burn-in
iteration: 1 chain x 400 draws) with the log-likelihood of each of the 32 published numbers it
fits, and writes OUT_DIR/posterior_trace.png and OUT_DIR/posterior_forest.png (default: out/).
The forest plot shows each constant over its posterior median on a log axis, so constants of
any unit share it and a wide interval reads as a factor (docs/calibration.md, the
identifiability table).
"""
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import arviz as az
import matplotlib.pyplot as plt

import mudpen

data = Path(__file__).resolve().parents[2] / "data"
run = mudpen.load_posterior(data / "posterior.csv")
idata = run.to_inference_data()
out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path("out")
out.mkdir(parents=True, exist_ok=True)

az.plot_trace(idata, figsize=(12, 2 * len(run.names)))
plt.gcf().suptitle(f"data/posterior.csv: walker 0, every {run.thin}th iteration")
plt.gcf().tight_layout(rect=(0, 0, 1, 0.985))
plt.gcf().savefig(out / "posterior_trace.png", dpi=90)
plt.close("all")

(ax,) = az.plot_forest(
    idata, combined=True, hdi_prob=0.9, transform=lambda ds: ds / ds.median(), figsize=(7, 6)
)
ax.set_xscale("log")
ax.axvline(1.0, color="k", lw=0.5)
ax.set_title("constant / its median: 90 % HDI, quartiles", fontsize=10)
ax.figure.tight_layout()
ax.figure.savefig(out / "posterior_forest.png", dpi=110)
plt.close("all")
elpd = az.loo(idata, var_name="published").elpd_loo
print(f"wrote {out / 'posterior_trace.png'} and {out / 'posterior_forest.png'}; {run}; elpd_loo {elpd:.1f}")
