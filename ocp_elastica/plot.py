"""Plots: the deformed shape r(s) with its phases, θ(s), and the material force C(s)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .solution import Solution


def plot_solution(sol: Solution, path: str | Path | None = None, samples: int = 400):
    """Shape (phases coloured, loaded end marked), θ(s) and C(s); saved to `path` if given."""
    import matplotlib

    if path is not None:
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax0, ax1) = plt.subplots(1, 2, figsize=(10, 4.2))
    ell = sol.length
    colours = {"free": "tab:blue", "fixed": "tab:orange"}
    for ph in sol.phases:
        if ph["length"] <= 0:
            continue
        s = np.linspace(ph["start"], ph["start"] + ph["length"], max(8, int(samples * ph["length"] / ell)))
        r = sol.position(s)
        ax0.plot(r[:, 0], r[:, 1], color=colours[ph["kind"]], lw=2.5 if ph["kind"] == "fixed" else 2,
                 label=f"{ph['name']} ({ph['kind']})")
        th = sol.theta(s[:-1] if ph is not sol.phases[-1] else s)
        ax1.plot(s[: th.size] / ell, th, color=colours[ph["kind"]])
    r0 = sol.position(0.0)[0]
    ax0.plot(*r0, "ko", ms=5, label="ξ = 0")
    ax0.axhline(0.0, color="gray", lw=0.6, ls=":")
    ax0.set_aspect("equal", adjustable="datalim")
    ax0.set_xlabel("X / ℓ" if ell == 1 else "X")
    ax0.set_ylabel("Y / ℓ" if ell == 1 else "Y")
    free = ", ".join(f"{k} = {v:.6g}" for k, v in sol.free.items())
    ax0.set_title(f"{sol.scene}: {free}", fontsize=9)
    ax0.legend(fontsize=7)
    ax1.set_xlabel("s / ℓ")
    ax1.set_ylabel("θ(s) [rad]")
    ax1.grid(alpha=0.3)
    params = ", ".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}" for k, v in sol.params.items()
                       if v is not None)
    fig.suptitle(params, fontsize=8)
    fig.tight_layout()
    if path is not None:
        fig.savefig(path, dpi=120)
        plt.close(fig)
    return fig
