# %% [markdown]
# # The ground test's cable-length sweep (the paper's Fig. 12)
#
# The satellite's ground test hangs the yokes and panels on cables from ceiling anchors.
# The paper ran it with two cable lengths and found that the main body's yaw, and the
# deployment, depend on them. Here the cable length is swept from 12 to 18 m on a local
# Dask cluster (two worker processes), each case a flexible ground-test run with the
# panel's first fixed-interface normal modes, and the results plotted.
#
# Run it as a script (`python examples/cable_sweep.py [--quick] [--out DIR]`) or cell by
# cell in Jupyter/VS Code. Needs `pip install ./crates/py[sweep] matplotlib`.

# %%
import argparse
import sys
from pathlib import Path

import numpy as np

import flexmb
from flexmb import satellite

args = argparse.ArgumentParser(description=__doc__)
args.add_argument("--quick", action="store_true", help="3 cable lengths, 4 s, 4 modes")
args.add_argument("--out", default="out/cable_sweep", help="output folder (cache and plot)")
args.add_argument("--config", default=None, help="satellite configuration (default: the built-in one)")
opts = args.parse_args([] if "ipykernel" in sys.modules else None)
out = Path(opts.out)

# %% [markdown]
# The panel, reduced once (content-addressed: a second run reads it back). Each case is
# the ground-test scene built for its cable length; `flexmb.sweep` calls the function with
# each value of the grid.

# %%
modes = 4 if opts.quick else 10
end_time = 4.0 if opts.quick else 10.0
metres = [12, 15, 18] if opts.quick else [12, 13, 14, 15, 16, 17, 18]
modal = satellite.panel(out / "work", modes, config=opts.config)


def ground(cable_length):
    return satellite.ground_test(cable_length, modal, end_time=end_time, config=opts.config)


if __name__ == "__main__":  # Dask's worker processes import this file: run the sweep once
    inches = [m / 0.0254 for m in metres]
    result = flexmb.sweep(ground, {"cable_length": inches}, cache=out / "cache", n_workers=2)
    table = result.table
    table["cable_m"] = table["cable_length"] * 0.0254
    print(table[["cable_m", "status", "latch_time.h00_a", "latch_time.h20_a", "latch_time.h10_a",
                 "yaw_deg.main", "peak_force.h10_a+h11_a", "run_wall_s"]].to_string(index=False))

    # %% [markdown]
    # The main body's yaw against time for each cable length (Fig. 12), and the latch
    # times against the cable length: the longer cable deploys more slowly.

    # %%
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4))
    for row in result.rows:
        r = flexmb.read_results(row["dir"])
        e0, e1, e2, e3 = (r[f"main.e{k}"] for k in range(4))
        yaw = np.degrees(np.arctan2(2 * (e0 * e3 + e1 * e2), 1 - 2 * (e2**2 + e3**2)))
        ax1.plot(r["time"], yaw, label=f"{row['cable_length'] * 0.0254:.0f} m")
    ax1.set(xlabel="time [s]", ylabel="main body yaw [deg]", title="Ground test: main body yaw")
    ax1.legend()
    for joint, label in [("h00_a", "yoke"), ("h10_a", "panel 1"), ("h20_a", "panel 2")]:
        ax2.plot(table["cable_m"], table[f"latch_time.{joint}"], "o-", label=label)
    ax2.set(xlabel="cable length [m]", ylabel="latch time [s]", title="Latch times")
    ax2.legend()
    fig.tight_layout()
    fig.savefig(out / "cable_sweep.png", dpi=120)
    print(f"wrote {out / 'cable_sweep.png'}")
