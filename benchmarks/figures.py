"""The figures of the benchmark reports: one plotting path for profiles and sweeps.

:func:`plot_lines` draws means with their 95 % intervals against a swept
value (``report.md``'s sweeps and the paper's Fig. 3 panels);
:func:`plot_profile` draws Dolan-More profiles. Every figure gives each line
its own colour, marker and dash (:func:`line_styles`) and puts the legend
outside the axes, so that no legend covers a curve and lines that coincide
stay distinguishable. :mod:`benchmarks.report` re-exports them.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import pandas as pd

__all__ = ["line_styles", "plot_lines", "plot_profile", "plot_sweep"]

# -- styles --------------------------------------------------------------------------------------
#: Line styles cycled over the labels of a figure: colour, marker and dash all change, so that curves that
#: coincide (several exact methods with the same optimum) stay distinguishable.
_COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown", "tab:pink", "tab:gray",
            "tab:olive", "tab:cyan", "black")
_MARKERS = ("o", "s", "^", "v", "D", "P", "X", "<", ">", "*", "h")
_DASHES = ("-", "--", "-.", ":", (0, (5, 1, 1, 1)), (0, (3, 1, 1, 1, 1, 1)))


def line_styles(labels: Sequence[str], fixed: dict[str, dict] | None = None) -> dict[str, dict]:
    """A distinct ``(color, marker, linestyle)`` for every label (``fixed`` overrides some)."""
    out = {}
    for i, lab in enumerate(labels):
        out[lab] = {"color": _COLOURS[i % len(_COLOURS)], "marker": _MARKERS[i % len(_MARKERS)],
                    "linestyle": _DASHES[i % len(_DASHES)]}
        out[lab].update((fixed or {}).get(lab, {}))
    return out


def _axes(ax, width: float = 7.5):
    """``(fig, ax)``: a new figure when ``ax`` is None (then the caller saves and closes it)."""
    import matplotlib.pyplot as plt

    if ax is not None:
        return None, ax
    return plt.subplots(figsize=(width, 4.2))


def _finish(fig, ax, path: Path | None):
    """Legend outside the axes (it never covers a curve); save and close when ``path`` is given."""
    import matplotlib.pyplot as plt

    handles, _ = ax.get_legend_handles_labels()
    if handles:
        ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0, frameon=False)
    if fig is not None and path is not None:
        fig.tight_layout()
        fig.savefig(path, dpi=110, bbox_inches="tight")
        plt.close(fig)
    return ax


def plot_profile(prof: pd.DataFrame, title: str, path: Path | None = None, ax=None):
    """Step curves of :func:`performance_profile`, one style per method; saved to ``path`` if given.

    Curves that coincide are drawn thinner the later they come, so that each one
    shows beside the others.
    """
    from matplotlib.ticker import ScalarFormatter

    fig, ax = _axes(ax)
    labels = list(dict.fromkeys(prof["label"]))
    styles = line_styles(labels)
    for i, lab in enumerate(labels):
        d = prof[prof["label"] == lab]
        st = styles[lab]
        ax.step(d["tau"], d["share"], where="post", label=lab, color=st["color"], linestyle=st["linestyle"],
                linewidth=max(3.0 - 0.22 * i, 0.9), marker=st["marker"], markevery=max(len(d) // 6, 1),
                markersize=4, alpha=0.9)
    ax.set_xscale("log", base=2)
    ax.xaxis.set_major_formatter(ScalarFormatter())
    ax.set_xlabel("tau (ratio to the best on the instance, log scale)")
    ax.set_ylabel("share of instances")
    ax.set_ylim(0, 1.05)
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3)
    return _finish(fig, ax, path)


def plot_lines(data: pd.DataFrame, x: str, *, label: str = "label", mean: str = "mean", ci: str | None = "ci95",
               xlabel: str = "", ylabel: str = "", title: str = "", styles: dict[str, dict] | None = None,
               path: Path | None = None, ax=None):
    """One line per ``label`` of ``mean`` against ``x``, with its 95 % interval (+- ``ci``).

    The one plotting path of the sweep figures (``report.md``'s and the
    paper's). Distinct styles (:func:`line_styles`), legend outside. With up
    to four lines the intervals are shaded bands; with more, bands would pile
    into one blur, so each line is shifted sideways by a small step (at most
    a fortieth of the x range in all) and its intervals are error bars:
    lines that coincide stay visible side by side.
    """
    fig, ax = _axes(ax)
    labels = list(dict.fromkeys(data[label]))
    styles = line_styles(labels, styles)
    xs = pd.to_numeric(data[x], errors="coerce")
    span = float(xs.max() - xs.min()) if len(xs) and xs.max() > xs.min() else 1.0
    many = len(labels) > 4
    step = span / 40.0 / max(len(labels) - 1, 1) if many else 0.0
    for i, lab in enumerate(labels):
        g = data[data[label] == lab].sort_values(x)
        st = styles[lab]
        gx = pd.to_numeric(g[x], errors="coerce") + (i - (len(labels) - 1) / 2) * step
        band = g[ci].fillna(0.0) if ci is not None and ci in g else None
        if many and band is not None:
            ax.errorbar(gx, g[mean], yerr=band, label=lab, color=st["color"], marker=st["marker"] or None,
                        linestyle=st["linestyle"], markersize=4, capsize=2, elinewidth=0.8, linewidth=1.2)
            continue
        ax.plot(gx, g[mean], label=lab, color=st["color"], marker=st["marker"] or None,
                linestyle=st["linestyle"], markersize=5)
        if band is not None:
            ax.fill_between(gx, g[mean] - band, g[mean] + band, color=st["color"], alpha=0.15, lw=0)
    ax.set_xlabel(xlabel or x)
    ax.set_ylabel(ylabel)
    ax.set_title(title + (" (lines shifted sideways to show them all)" if many else ""), fontsize=9)
    ax.grid(alpha=0.3)
    return _finish(fig, ax, path)


def plot_sweep(summary: pd.DataFrame, family: str, param: str, path: Path | None = None, ax=None):
    """Mean completion time against the swept parameter with 95 % bands (:func:`sweep_summary`)."""
    d = summary[(summary["family"] == family) & (summary["sweep_param"] == param)]
    return plot_lines(d, "sweep_value", xlabel=param, ylabel="completion time (s), mean and 95 % CI",
                      title=family, path=path, ax=ax)


