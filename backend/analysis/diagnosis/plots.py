"""PNG plots of a diagnosis (matplotlib Agg): residual against time and against speed, before
and after the found effect(s), per signal. Written only when an output directory is given."""

from __future__ import annotations

from pathlib import Path


def write_plots(pd: dict, report, out_dir: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    label = "+".join(pd["found"])
    for sig in pd["before"]:
        before, after = pd["before"][sig], pd["after"][sig]
        fig, ax = plt.subplots(3, 1, figsize=(10, 9))
        ax[0].plot(pd["t_s"], before, ".", ms=1.5, label="nominal", alpha=0.6)
        ax[0].plot(pd["t_s"], after, ".", ms=1.5, label=f"with {label}", alpha=0.6)
        ax[0].set_xlabel("t (s)")
        ax[0].set_ylabel(f"residual {sig} (normalised)")
        ax[0].legend(markerscale=6)
        ax[1].plot(pd["speed"], before, ".", ms=1.5, alpha=0.5, label="nominal")
        ax[1].plot(pd["speed"], after, ".", ms=1.5, alpha=0.5, label=f"with {label}")
        ax[1].set_xlabel("speed (position units / s)")
        ax[1].set_ylabel("residual")
        ax[1].legend(markerscale=6)
        meas = pd["measured"][sig]
        scale = pd["scales"][sig]
        n = min(len(meas), 1500)
        ax[2].plot(pd["t_s"][:n], meas[:n], "k-", lw=1, label="measured")
        ax[2].plot(pd["t_s"][:n], meas[:n] + before[:n] * scale, lw=0.8, label="nominal prediction")
        ax[2].plot(pd["t_s"][:n], meas[:n] + after[:n] * scale, lw=0.8, label=f"with {label}")
        ax[2].set_xlabel("t (s)")
        ax[2].set_ylabel(sig)
        ax[2].legend()
        fig.suptitle(f"{report.metric}: held-out before/after, {sig}")
        fig.tight_layout()
        p = out_dir / f"diagnosis_{sig}.png"
        fig.savefig(p, dpi=90)
        plt.close(fig)
        paths.append(p)
    fig, ax = plt.subplots(figsize=(9, 4))
    names = [e.name for e in report.effects]
    ax.barh(names[::-1], [e.shrink for e in report.effects][::-1])
    ax.set_xlabel("held-out shrink = 1 - error_after / error_before")
    ax.axvline(0, color="k", lw=0.5)
    fig.tight_layout()
    p = out_dir / "diagnosis_ranking.png"
    fig.savefig(p, dpi=90)
    plt.close(fig)
    paths.append(p)
    return paths
