"""Figures and the markdown summary of ``pumactl hdl-explore``."""

from __future__ import annotations

from pathlib import Path

from hdl_gen.toolchain import synth
from pumactl.io.files import save_figure


def pareto_front(points: list[tuple[float, float]]) -> list[int]:
    """Indices of the points no other point beats on both coordinates (lower is better)."""
    front = []
    for i, (x, y) in enumerate(points):
        if not any((x2 <= x and y2 <= y) and (x2 < x or y2 < y) for x2, y2 in points):
            front.append(i)
    return sorted(front, key=lambda i: points[i])


def figures(rows: list[dict], folder: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    folder.mkdir(parents=True, exist_ok=True)
    ok = [r for r in rows if r["feasible"] and "luts" in r]
    if not ok:
        return
    specs = [("pareto_error_luts", "luts", "LUTs", "rms_rel_error",
              "tracking RMS vs float, max over step / step_noise (%)"),
             ("pareto_error_mult18", "mult18", "MULT18X18", "rms_rel_error",
              "tracking RMS vs float, max over step / step_noise (%)"),
             ("pareto_time_luts", "luts", "LUTs", "computation_time_us",
              "computation time, latency / estimated Fmax (us)")]
    for name, xkey, xlabel, ykey, ylabel in specs:
        fig, ax = plt.subplots(figsize=(7, 4.5))
        for datapath, marker in (("smc", "o"), ("full", "s")):
            sel = [r for r in ok if r["datapath"] == datapath]
            if not sel:
                continue
            scale = 100.0 if ykey == "rms_rel_error" else 1.0
            xs = [r[xkey] for r in sel]
            ys = [r[ykey] * scale for r in sel]
            label = "SMC-only datapath" if datapath == "smc" else "full controller"
            ax.scatter(xs, ys, marker=marker, alpha=0.6, label=label)
            front = pareto_front(list(zip(xs, ys, strict=True)))
            ax.plot([xs[i] for i in front], [ys[i] for i in front], "-", lw=1)
        cap = synth.XA3S1600E
        if xkey == "luts":
            ax.axvline(synth.PAPER["LUTs"], color="k", ls=":", lw=1, label="paper: 610 LUTs")
            ax.axvline(cap["LUTs"], color="r", ls="--", lw=1,
                       label=f"XA3S1600E: {cap['LUTs']} LUTs")
            ax.set_xscale("log")
        if xkey == "mult18":
            ax.axvline(synth.PAPER["MULT18X18"], color="k", ls=":", lw=1,
                       label="paper: 27 MULT18X18")
            ax.axvline(cap["MULT18X18"], color="r", ls="--", lw=1,
                       label=f"XA3S1600E: {cap['MULT18X18']} MULT18X18")
        if ykey == "computation_time_us":
            ax.axhline(synth.PAPER["computation_time_us"], color="r", ls=":", lw=1,
                       label="paper: 0.1 us")
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        fig.tight_layout()
        save_figure(fig, folder / f"{name}.png", dpi=120)
        plt.close(fig)


def _design(r: dict) -> str:
    if r["architecture"] == "serial":
        return (f"{r['datapath']}, {r['word_length']} bits, serial on {r['multipliers']} "
                f"multiplier(s), {r['gains']} gains")
    return (f"{r['datapath']}, {r['word_length']} bits, {r['architecture']}, pipeline "
            f"{r['pipeline']}, {r['gains']} gains")


def _figures(r: dict) -> str:
    return (f"{r['luts']} LUTs, {r['ffs']} FF, {r['mult18']} MULT18X18, "
            f"{r['fmax_mhz']:.1f} MHz (estimate), {r['latency_cycles']} cycles = "
            f"{r['computation_time_us']:.3f} us, tracking RMS "
            f"{100 * r['rms_rel_error']:+.3f} % vs float (max |.| over step, step_noise)")


def markdown(result: dict) -> str:
    rows, budget = result["rows"], result["budget"]
    lines = ["# Word-length and architecture exploration", "",
             f"{len(rows)} designs; error budget: tracking RMS within {100 * budget:g} % of the "
             "float controller (or 1e-4 rad) on step and step_noise.", "",
             "## Recommendation (smallest design within the budget)", ""]
    for datapath, label in (("smc", "SMC-only datapath"), ("full", "full controller")):
        r = result["recommendation"].get(datapath)
        lines.append(f"- **{label}**: " + (f"{_design(r)}: {_figures(r)}" if r
                                           else "no design within the budget was explored"))
    lines += ["", "## Against the paper (610 LUTs, 27 MULT18X18, 397 registers, 63.29 MHz, "
              "0.1 us)", ""]
    paper = result["paper"]
    if paper["meeting_all"]:
        lines.append("SMC-only designs that meet or beat every paper figure at once:")
        lines += [f"- {_design(r)}: {_figures(r)}" for r, _ in paper["meeting_all"]]
    else:
        lines.append("No SMC-only design explored meets every paper figure at once. The "
                     "closest (fewest figures missed):")
        for r, m in paper["closest"]:
            missed = ", ".join(k for k, v in m.items() if not v)
            lines.append(f"- {_design(r)}: {_figures(r)}; misses: {missed}")
    full = [r for r in rows if r["datapath"] == "full" and r["feasible"] and "luts" in r]
    if full:
        lines += ["", "Full controller (three fuzzy estimators):"]
        lines += [f"- {_design(r)}: {_figures(r)}" for r in full]
    bad = [r for r in rows if not r["feasible"]]
    if bad:
        lines += ["", "## Rejected points", ""]
        lines += [f"- {r['name']}: {r['reason']}" for r in bad]
    lines += ["", "Figures: `figures/pareto_error_luts.png`, `figures/pareto_error_mult18.png`, "
              "`figures/pareto_time_luts.png`; every point: `explore.csv`.", ""]
    return "\n".join(lines)
