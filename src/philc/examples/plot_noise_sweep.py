"""The figure of ``examples/noise_sweep.toml``: learned cost over the noise floor, and rejections.

    philc sweep examples/noise_sweep.toml --workers 2 --out results/noise_sweep
    python examples/plot_noise_sweep.py results/noise_sweep docs/noise_sweep.png

Left: the noise-free cost of the learned input over the estimated floor ½Σσ²L, against σ, per
law (median over the noise seeds); the line at 1 is the floor. Right: the share of trials that
were rejected candidates.
"""

from __future__ import annotations

import sys
from pathlib import Path

import matplotlib
import matplotlib.ticker

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import xarray as xr  # noqa: E402


def main(sweep_dir: str, out: str) -> int:
    ds = xr.open_dataset(Path(sweep_dir) / "results.nc")
    std = ds["noise.std"].values
    noisy = std > 0
    fig, (left, right) = plt.subplots(1, 2, figsize=(9, 3.6), constrained_layout=True)
    methods = [str(m) for m in ds["method"].values]
    for i, method in enumerate(methods):
        pick = ds.isel(method=i)
        ratio = pick["true_over_floor"].median("noise.seed").values
        rejected = pick["rejected_fraction"].median("noise.seed").values
        left.plot(std[noisy] * 1e3, ratio[noisy], "o-", label=method)
        right.plot(std * 1e3, 100 * rejected, "o-", label=method)
    left.axhline(1.0, color="k", lw=0.8, ls="--")
    left.set(xscale="log", yscale="log", xlabel="σ [mrad]", ylabel="noise-free cost / floor")
    left.set_title("learned input against the noise floor")
    left.set_xticks(std[noisy] * 1e3, [f"{v:g}" for v in std[noisy] * 1e3])
    left.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
    right.set(xlabel="σ [mrad]", ylabel="rejected trials [%]", title="wasted experiments")
    right.set_xscale("symlog", linthresh=0.3)
    right.set_xticks(std * 1e3, [f"{v:g}" for v in std * 1e3])
    right.legend(fontsize=8)
    fig.suptitle("paper's tracking problem, 200 periods (median of 2 noise seeds)", fontsize=10)
    fig.savefig(out, dpi=110)
    print(out)
    for i, method in enumerate(methods):
        pick = ds.isel(method=i)
        r = pick["true_over_floor"].median("noise.seed").values
        j = pick["rejected_fraction"].median("noise.seed").values
        cells = ", ".join(
            f"σ={s:g}: {'-' if not s else f'{x:.3g}×'} / {100 * q:.1f} %"
            for s, x, q in zip(std, r, j, strict=True)
        )
        print(f"{method}: {cells}")
    return 0


if __name__ == "__main__":
    if len(sys.argv) != 3:
        print(__doc__)
        sys.exit(2)
    sys.exit(main(sys.argv[1], sys.argv[2]))
