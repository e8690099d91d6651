"""Normal force on every link during the fast wrap, hybrid against gentle (one figure).

    python docs/gentle-contact/plot_fast_wrap.py HYBRID_RUN GENTLE_RUN OUT.png

Each run folder holds a ``log.npz`` (``hrsm run``); the figure shows 2-5 s, where the wrap
closed in 2 s meets the truss.
"""

from __future__ import annotations

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np


def main(hybrid: Path, gentle: Path, out: Path) -> None:
    """Plot both runs' link normal forces side by side into ``out``."""
    figure, axes = plt.subplots(1, 2, figsize=(11, 3.8), sharey=True)
    for ax, (label, folder) in zip(axes, (("hybrid", hybrid), ("gentle", gentle)), strict=True):
        with np.load(folder / "log.npz") as log:
            t, force = log["time"], log["link_normal_force"]
        window = (t >= 2.0) & (t <= 5.0)
        for link in range(force.shape[1]):
            if force[window, link].max() > 1.0:
                ax.plot(t[window], force[window, link], lw=0.8, label=f"link {link + 1}")
        ax.set_title(f"{label}: peak {force.max():.0f} N", fontsize=9)
        ax.set_xlabel("t [s]")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("normal force [N]")
    axes[1].legend(fontsize=6, ncol=2)
    figure.suptitle("Scenario 1, wrap closed in 2 s (seed 1)", fontsize=9)
    figure.tight_layout()
    figure.savefig(out, dpi=110)


if __name__ == "__main__":
    main(Path(sys.argv[1]), Path(sys.argv[2]), Path(sys.argv[3]))
