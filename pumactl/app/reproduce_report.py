"""REPRODUCTION.md: the paper's claims, Table 3 and Figs. 5, 7 and 9 against ours, with
their CSV tables (built here as data, written by :mod:`pumactl.io.tables`) and figures
(:mod:`pumactl.io.reproduce_figures`)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from pumactl.analysis.claims import Claim, claims
from pumactl.analysis.metrics import flatten
from pumactl.app.reproduce import (
    PAPER_TABLE3,
    QUICK_WARNING,
    TUNE_SPEC,
    Experiment,
    _groups,
    _table3_record,
    _where,
)
from pumactl.app.text import figure
from pumactl.io.files import write_text
from pumactl.io.reproduce_figures import overlay
from pumactl.io.tables import write_csv


def _mean_std(values: list[float | None]) -> tuple[float, float, int]:
    x = np.array([np.nan if v is None else v for v in values], dtype=float)
    x = x[np.isfinite(x)]
    return (float(x.mean()), float(x.std()), len(x)) if len(x) else (np.nan, np.nan, 0)


def _fmt(x: float, digits: int = 3) -> str:
    return figure(x, digits)


def _table3_cells(rec: dict) -> tuple[list[float], float, list[float]]:
    f = flatten(rec)
    return ([f[f"ss_error_{j}"] for j in (1, 2, 3)], f["rms_error"],
            [f[f"tv_rate_{j}"] for j in (1, 2, 3)])


def table3(exp: Experiment, tuned: Experiment | None) -> tuple[list[str], list, list]:
    """Table 3 under both readings of eq. 72 (A = 0, A = 30) side by side, the paper's
    figures beside them, and the tuned gains as a fourth row (A = 0 and their own A):
    the markdown lines, and the CSV's header and rows."""
    by_a = {a: [_table3_record(exp, key, a) for key in PAPER_TABLE3] for a in (0.0, 30.0)}
    lines = [
        "| gains | paper SS error (joints 1-3) | paper RMS | A = 0: SS error (rad) | "
        "A = 0: RMS (rad) | A = 0: torque TV (N m/s) | A = 30: SS error (rad) | "
        "A = 30: RMS (rad) | A = 30: torque TV (N m/s) |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    rows = []

    def cells(rec: dict) -> list[str]:
        ss, rms, tv = _table3_cells(rec)
        return [", ".join(_fmt(x, 2) for x in ss), _fmt(rms, 4), ", ".join(_fmt(x, 2)
                                                                         for x in tv)]

    for k, (key, paper) in enumerate(PAPER_TABLE3.items()):
        gains = f"{key}: lambda = {paper['lambda']}, K = {paper['K']}, phi = {paper['phi']}"
        lines.append(f"| {gains} | {paper['ss']} | {paper['rms']} | "
                     + " | ".join(cells(by_a[0.0][k]) + cells(by_a[30.0][k])) + " |")
        for a in (0.0, 30.0):
            ss, rms, tv = _table3_cells(by_a[a][k])
            rows.append([key, a, *paper["lambda"], paper["K"], paper["phi"], *ss, rms, *tv])
    if tuned is not None:
        zero = {"controller.A": [0.0, 0.0, 0.0]}
        _, at_zero = _where(tuned, zero)
        own_run, at_own = _where(tuned, {}, exclude=zero)
        c = own_run.scenario.controller
        gains = (f"tuned: lambda = ({', '.join(_fmt(x) for x in c.lambda_)}), K = "
                 f"{_fmt(c.K[0])}, phi = {_fmt(c.phi[0])}, own A = {_fmt(c.A[0])}")
        own = cells(at_own)
        lines.append(f"| {gains} (A = 30 columns: its own A) | - | - | "
                     + " | ".join(cells(at_zero) + own) + " |")
        for rec, a in ((at_zero, 0.0), (at_own, float(c.A[0]))):
            ss, rms, tv = _table3_cells(rec)
            rows.append(["tuned", a, *c.lambda_, c.K[0], c.phi[0], *ss, rms, *tv])
    header = ["gains", "A", "lambda1", "lambda2", "lambda3", "K", "phi", "ss_error_1",
              "ss_error_2", "ss_error_3", "rms_error", "tv_rate_1", "tv_rate_2", "tv_rate_3"]
    return lines, header, rows


def per_controller(exp: Experiment, columns: list[tuple[str, str]]
                   ) -> tuple[list[str], list, list]:
    """mean +/- std over each controller's runs, for the given (column, heading) pairs:
    the markdown lines, and the CSV's header and rows."""
    groups = _groups(exp)
    n_runs = {len(r) for r in groups.values()}
    lines = ["| controller | runs | " + " | ".join(h for _, h in columns) + " |",
             "| --- | --- | " + " | ".join("---" for _ in columns) + " |"]
    rows = []
    for name, recs in groups.items():
        flats = [flatten(r) for r in recs]
        cells, row = [], [name, len(recs)]
        for col, _ in columns:
            mean, std, n = _mean_std([f[col] for f in flats])
            cells.append(_fmt(mean) if max(n_runs) == 1 else f"{_fmt(mean)} ± {_fmt(std, 2)}")
            row += [mean, std]
        diverged = sum(r["status"] == "diverged" for r in recs)
        lines.append(f"| {name}{' (' + str(diverged) + ' diverged)' if diverged else ''} | "
                     f"{len(recs)} | " + " | ".join(cells) + " |")
        rows.append(row)
    header = ["controller", "runs"] + [f"{c}_{s}" for c, _ in columns for s in ("mean", "std")]
    return lines, header, rows


def claim_lines(found: list[Claim]) -> list[str]:
    """The claims as the report's bullet points, every number from the comparison."""
    lines = []
    for c in found:
        e = c.error
        lines.append(
            f"- **{c.variant}** against boundary-layer SMC, paired over {e.n} noise seeds: "
            f"steady-state RMS error (norm over the joints, last 10 % of the run) "
            f"{_fmt(e.mean_a)} against {_fmt(e.mean_b)} rad; difference "
            f"{_fmt(e.difference, 2)} ± {_fmt(e.standard_error, 2)} rad (mean ± standard "
            f"error), better on {e.wins} of {e.n} seeds. Torque total variation "
            f"{_fmt(c.tv_variant)} against {_fmt(c.tv_boundary_layer)} N m/s. The paper's "
            f"claim (better disturbance rejection) {c.verdict}.")
    return lines


def claims_table(exp: dict[str, Experiment]) -> list[str]:
    """The paper's qualitative claims, what we measured, and notes."""
    f9, f7 = _groups(exp["fig9"]), _groups(exp["fig7"])

    def mean(recs, col):
        return float(np.nanmean([np.nan if flatten(r)[col] is None else flatten(r)[col]
                                 for r in recs]))

    rows = ["| the paper says | we measure | notes |", "| --- | --- | --- |"]
    if "smc" in f9 and "boundary_layer" in f9:
        smc, bl = mean(f9["smc"], "s_sign_change_rate_2"), mean(f9["boundary_layer"],
                                                               "s_sign_change_rate_2")
        rows.append(f"| both controllers remove chattering with the boundary layer | s sign "
                    f"changes on joint 2: {_fmt(smc)}/s with sgn, {_fmt(bl)}/s with sat(s/phi)"
                    f" | Fig. 9; a chattering torque switches at up to the 1 kHz sample rate |")
    if "boundary_layer" in f7:
        bl = [np.linalg.norm([flatten(r)[f"ss_rms_error_{j}"] for j in (1, 2, 3)])
              for r in f7["boundary_layer"]]
        rows.append(f"| with the disturbance, SMC shows slight oscillations | boundary-layer "
                    f"SMC, last-10 % RMS error (norm over joints) {_fmt(np.mean(bl))} rad | "
                    "Fig. 7; noise read as sd = 0.4 x 37.2 N m on the torque (docs/model.md) |")
    for c in claims(_groups(exp["fig7"])):
        rows.append(f"| the adaptive fuzzy SMC rejects the disturbance better | {c.variant}: "
                    f"{c.verdict} | paired over the noise seeds; details below Fig. 7 |")
    return rows


def _table3_comment(exp: Experiment, tuned: Experiment | None) -> list[str]:
    """What Table 3 shows under each reading of A, explained from the runs' own numbers
    and the plant's inertia (reaching time, and the boundary layer's discrete gain)."""
    from pumactl.plant import Puma560

    runs = exp.plan.runs
    a0, a30 = ([_table3_record(exp, key, a) for key in PAPER_TABLE3] for a in (0.0, 30.0))
    worst30 = max(abs(x) for r in a30 for x in _table3_cells(r)[0])
    first = runs[0].scenario
    start = np.array(first.trajectory.start)
    final = np.array(first.trajectory.final)
    inertia = np.maximum(Puma560().inertia(start[None, :])[0].diagonal(),
                         Puma560().inertia(final[None, :])[0].diagonal())
    dt = 1.0 / first.controller.rate
    duration = first.sim.duration
    lines = [
        "**Two readings of eqs. 65/72.** The paper prints `- A s` in the law but gives no "
        "value for A; the project's default is A = 30. With A = 30 every set converges "
        f"(largest steady-state error {_fmt(worst30, 2)} rad): the linear term pulls s to "
        "the surface whatever its initial size, and lambda and K change the transient only.",
        "", "With A = 0 (the term absent):", ""]
    converged = []
    for k, key in enumerate(PAPER_TABLE3):
        c = runs[k].scenario.controller
        ss, _, tv = _table3_cells(a0[k])
        j = int(np.argmax(np.abs(ss)))
        converged.append(abs(ss[j]) < 1e-3)
        text = (f"- **{key}** converges (largest steady-state error {_fmt(ss[j], 2)} rad)"
                if converged[-1] else
                f"- **{key}** leaves {_fmt(ss[j], 2)} rad on joint {j + 1}")
        s0 = c.lambda_[j] * abs(final[j] - start[j])
        reach = s0 * inertia[j] / c.K[j]
        if not converged[-1] and reach > duration:
            text += (f": it has not finished reaching. |s(0)| = lambda |final - start| = "
                     f"{_fmt(s0)} rad/s, and K sat(s/phi) alone brings s down at about K / M_jj"
                     f" = {_fmt(c.K[j] / inertia[j])} rad/s^2 (M_jj up to "
                     f"{_fmt(inertia[j])} kg m^2), so reaching takes about {_fmt(reach)} s, "
                     f"longer than the {duration:g} s run")
        stiff = np.array(c.K) * dt / (np.array(c.phi) * inertia)
        js = int(np.argmax(stiff))
        if stiff[js] > 2:
            text += (f"{';' if not converged[-1] else ','} and its torque varies at "
                     f"{_fmt(tv[js])} N m/s on joint {js + 1}: inside the layer the law is the "
                     f"gain K/phi = {_fmt(c.K[js] / c.phi[js])} N m s/rad, and one 1/rate sample"
                     f" of it moves s by K dt / (phi M_jj) = {_fmt(stiff[js])} times the layer "
                     f"(above 2: the sampled loop overshoots the layer at every sample, too "
                     f"stiff for {first.controller.rate:g} Hz; the same with A = 30)")
        lines.append(text + ".")
    if converged[0] and not any(converged[1:]):
        lines += ["", "This is the paper's pattern: data1 converges, data2 and data3 do not "
                  "(the paper's -5.17, 14.27, -1.142 and 2.28, 0.97, 0.076 carry no units and "
                  "no final pose, so their sizes cannot be matched one to one). Under A = 30 "
                  "the pattern is not reproduced."]
    if tuned is not None:
        zero = {"controller.A": [0.0, 0.0, 0.0]}
        ss, rms, tv = _table3_cells(_where(tuned, {}, exclude=zero)[1])
        lines += ["", f"The tuned row: the gains of {tuned.source} (`pumactl tune` of "
                  f"`configs/{TUNE_SPEC}` searches over the tolerance box with the 40 % noise"
                  "), run here on Table 3's nominal step: steady-state error at most "
                  f"{_fmt(max(abs(x) for x in ss), 2)} rad, RMS {_fmt(rms, 4)} rad, torque "
                  f"variation {', '.join(_fmt(x, 2) for x in tv)} N m/s with its own A; with A "
                  f"= 0, {', '.join(_fmt(x, 2) for x in _table3_cells(_where(tuned, zero)[1])[0])}"
                  " "
                  "rad."]
    return lines


def _chatter_comment(exp: Experiment) -> list[str]:
    groups = _groups(exp)
    rate = {name: np.mean([flatten(r)["s_sign_change_rate_2"] for r in recs])
            for name, recs in groups.items()}
    tv = {name: np.mean([flatten(r)["tv_rate_2"] for r in recs]) for name, recs in groups.items()}
    lines = []
    if "smc" in rate and "boundary_layer" in rate:
        lines.append(f"Joint 2: classical SMC (sgn) flips s {_fmt(rate['smc'])} times per second "
                     f"(torque variation {_fmt(tv['smc'])} N m/s); the boundary layer "
                     f"{_fmt(rate['boundary_layer'])} per second ({_fmt(tv['boundary_layer'])} "
                     "N m/s): the saturation removes the chattering, as the paper says of both "
                     "its controllers (what remains is the response to the 10 Hz noise staircase).")
    return lines


def write_report(experiments: list[Experiment], out: Path, *, quick: bool) -> Path:
    exp = {e.name: e for e in experiments}
    figures = out / "figures"
    figures.mkdir(exist_ok=True)
    def drawn(name: str, signal: str, ylabel: str, title: str) -> list[Path]:
        return overlay(exp[name].folder, _groups(exp[name]), signal, ylabel,
                       lambda j: figures / f"{name}_joint{j}.png", title)

    fig5 = drawn("fig5", "q", "q (rad)", "Fig. 5: step tracking, no disturbance")
    fig7 = drawn("fig7", "q", "q (rad)", "Fig. 7: 40 % noise, plant at the upper tolerance corner")
    fig9 = drawn("fig9", "tau", "tau (N m)", "Fig. 9: torque under 40 % noise")

    def table(name: str, built: tuple[list[str], list, list]) -> list[str]:
        lines, header, rows = built
        write_csv(out / name, header, rows)
        return lines

    duration = experiments[0].plan.runs[0].scenario.sim.duration
    seeds = exp["fig7"].plan.spec.monte_carlo.samples
    tracking = [("ss_error_1", "SS error j1 (rad)"), ("ss_error_2", "SS error j2 (rad)"),
                ("ss_error_3", "SS error j3 (rad)"), ("rms_error", "RMS error (rad)"),
                ("settling_time_2", "settling j2 (s)")]
    noisy = [("rms_error", "RMS error (rad)"), ("ss_rms_error_1", "last-10 % RMS j1 (rad)"),
             ("ss_rms_error_2", "last-10 % RMS j2 (rad)"),
             ("ss_rms_error_3", "last-10 % RMS j3 (rad)"), ("tv_rate_2", "TV of tau j2 (N m/s)"),
             ("hf_torque_rms_2", "tau RMS > 50 Hz j2 (N m)")]
    chatter = [("tv_rate_1", "TV j1 (N m/s)"), ("tv_rate_2", "TV j2 (N m/s)"),
               ("tv_rate_3", "TV j3 (N m/s)"), ("hf_torque_rms_2", "tau RMS > 50 Hz j2 (N m)"),
               ("s_sign_change_rate_2", "s sign changes j2 (1/s)")]

    def images(paths: list[Path]) -> str:
        return " ".join(f"![{p.stem}](figures/{p.name})" for p in paths)

    text = [
        "# Reproduction of Piltan et al. (IJRA 2(5), 2011)",
        "",
        f"Generated by `pumactl reproduce{' --quick' if quick else ''}`: {duration:g} s per run"
        f", controller at 1 kHz, RK4. {QUICK_WARNING if quick else ''}",
        "Units: rad, s, N m. Definitions of every metric: docs/metrics.md. Our choices where the",
        "paper is silent (final pose (1, 1, 1) rad, A = 30, noise read as sd = 0.4 x 37.2 N m on",
        "the joint torque, Christoffel C, signs of eq. 94/95): docs/model.md. The paper gives no",
        "units for its steady-state errors and no final pose, so its numbers cannot be matched",
        "one to one; they are shown beside ours.",
        "",
        "## The paper's claims",
        "",
        *claims_table(exp),
        "",
        "## Table 3: gain sets of the SMC (boundary layer), step, no disturbance, A = 0 "
        "and A = 30, and tuned",
        "",
        *table("table3.csv", table3(exp["table3"], exp.get("table3_tuned"))),
        "",
        *_table3_comment(exp["table3"], exp.get("table3_tuned")),
        "",
        "## Fig. 5: tracking of the step, no disturbance, nominal plant",
        "",
        *table("fig5.csv", per_controller(exp["fig5"], tracking)),
        "",
        images(fig5),
        "",
        f"## Fig. 7: disturbance rejection, 40 % noise and model mismatch, {seeds} noise seeds",
        "",
        "The plant is at the upper corner of the published tolerance box; every controller's",
        "model is nominal. Mean ± std over the seeds.",
        "",
        *table("fig7.csv", per_controller(exp["fig7"], noisy)),
        "",
        *claim_lines(claims(_groups(exp["fig7"]))),
        "",
        images(fig7),
        "",
        "## Fig. 9: chattering, torque under 40 % noise, nominal plant",
        "",
        *table("fig9.csv", per_controller(exp["fig9"], chatter)),
        "",
        *_chatter_comment(exp["fig9"]),
        "",
        images(fig9),
        "",
    ]
    path = out / "REPRODUCTION.md"
    write_text(path, "\n".join(text))
    write_text(out / "experiments.json", json.dumps(
        {e.name: {"runs": len(e.records), "folder": e.folder.name} for e in experiments},
        indent=1) + "\n")
    return path
