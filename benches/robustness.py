"""The robustness study: writes docs/robustness.md (and the tuned run files).

    python benches/robustness.py [--budget 32] [--industrial-budget 24] [--rest-horizons 0.7]
        [--rest-deflections 0.02] [--workers 2] [--out docs/robustness.md]

1. The issue's table on the 36-machine box (m_K x {0.75, 1, 1.5, 2}, E x {0.9,
   1, 1.1}, T_1y x {0.8, 1, 1.2}, T_1x x 1.1; paper scenario, truth plant N = 3,
   rig noise, one-sample delay, noise seed 0) for controller 3 and row 3d,
   row 3d with the payload told and with the plant's exact parameters.
2. ``rf.tune`` for the lab rig and for the industrial mast over the box of the
   acceptance criteria (m_K x [0.75, 2], E x [0.9, 1.1], T_1y x [0.8, 1.2],
   T_1x x [0.9, 1.1]), two scenarios each, searching M, eta, mu and the
   observer noise with adaptation on, trained on the truth plants N = 3 and
   N = 6 and on Fig. 8; held-out figures only.
3. The tuned configurations on the held-out points and seeds per plant, with
   the payload announced per move (the adaptation's prior), and Fig. 8 (10
   mm deflection at kappa = 0.5, damped to 5 % within 0.5 s); row 3d on the
   same points.
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any, TypeVar

import rackfeeder as rf
from rackfeeder.runconfig import load_run
from rackfeeder.tuning import (
    OBSERVER_NOISE,
    RIG_PLANT,
    Bounds,
    DisturbanceRun,
    Run,
    TuneResult,
    evaluate,
    fig8,
    held_out_points,
    machine_controller,
    machine_scenarios,
    payload_told,
    summary,
    tune,
)
from rackfeeder.tuning.cli import parse_numbers

ISSUE_GRID = [
    {"m_K": a, "E": b, "T_1y": c, "T_1x": 1.1}
    for a in (0.75, 1.0, 1.5, 2.0)
    for b in (0.9, 1.0, 1.1)
    for c in (0.8, 1.0, 1.2)
]
R = TypeVar("R", Run, DisturbanceRun)
ROW_3D = rf.ControllerConfig.robust()
CONTROLLER_3 = dataclasses.replace(ROW_3D, horizon=36, eta=0.15, mu=1e-7)
ADAPTIVE = dataclasses.replace(ROW_3D, adaptation=rf.AdaptationSettings(enabled=True))


#: Everything in the output file from this line on is kept as it is.
KEEP = "<!-- The sections below are not written by benches/robustness.py. -->"

NOTES = [
    "## Method and limits",
    "",
    "- **Adaptation** (`rf_control::adaptation`, `controller.adaptation.enabled`): a least-"
    "squares estimate of the cage mass m_K from the beam row of the design model, "
    "M21 y_S'' + m22 v_1'' + D22 v_1' + K22 v_1 = 0, which is linear in m_K; the signals "
    "are the observer's carriage position and first-Ritz-coordinate estimate (the raw "
    "gauge biased the estimate by about +30 %: the foot strain also sees the higher "
    "modes), low-passed and differentiated by central differences; with `stiffness` "
    "the beam's E is fitted jointly (the row is linear in E too). Each move's data "
    "give one estimate, applied (`set_params`) 0.5 s after arrival (or at the end of the "
    "plan) and, with `in_motion` = n, up to n times during the move, if valid (enough "
    "samples and carriage acceleration, standard errors < 5 % of the priors, within "
    "0.5-3 x nominal m_K and 0.7-1.4 x nominal E), else the prior stays; the next move "
    "starts from it as m_K's prior, while E's prior is the nominal E in every move "
    "(weighted `stiffness_prior_factor` times m_K's: a prior carried from move to move "
    "let the biased joint fit drift, see below). Before any estimate or told payload "
    "the model runs on the prior `prior_factor` x the nominal m_K (the nominal m_K is "
    "the light end of the box). The controller's model and the modal observer's beam "
    "model take it. It runs inside `rf_control::ControlLoop`, so `rf.simulate` and the "
    "daemon run the same code (bit-identical, crates/rackfeederd/tests/sim_backend.rs); "
    "the daemon's telemetry (`m_K_model`, `m_K_raw`, `E_model`, `adapt`) and its "
    "`status` (`adaptation`) show the estimate. Allocation-free and deterministic "
    "(tests in crates/rf-control/tests/adaptation.rs, adaptive_loop.rs, cycle_no_alloc.rs "
    "and crates/rackfeederd/tests/no_alloc.rs). Which of these each machine's run file "
    "uses was chosen on the training sample by `benches/adaptation_choice.py` (section "
    "below); the search here keeps them.",
    "- **Announced payload**: an m_K told to the controller (a scheduled payload change "
    "in simulation, an order's `payload_kg` > 0 in the daemon) becomes the prior plus the "
    "correction learned so far (applied - told); before any estimate it replaces the "
    "`prior_factor` shift, and an order with no payload (0 kg) keeps it (unknown load). "
    "While the m_K is told, its prior weighs `announced_weight_factor` times more (E's "
    "prior weight unchanged): with the payload known, the adaptation is left mostly E "
    "to learn, and the in-move m_K estimates no longer swing the model (lab rig, six-mode "
    "plant at m_K x 1.88, E x 0.92: 11.25 -> 16.8 -> 12.9 -> 10.5 kg in the first move "
    "with factor 1, 11.25 -> 12.1 -> 11.9 -> 10.7 kg with 30). Each run file's factor "
    "was chosen on the announced training runs by `benches/announced_weight.py` "
    "(section below); runs without an announced payload do not depend on it. "
    "In the tables, 'payload announced' gives the controller the plant's m_K from the "
    "start (the same load on every move; `tuning.payload_told`: `payload_known`, the "
    "design m_K taken as told), with "
    "adaptation on; the bound is 1.5 mm in every move (the issue's), scaled on the "
    "industrial mast like the others.",
    "- Without `stiffness` the estimate is an *effective* m_K: it absorbs the E and T_1y "
    "mismatch (at m_K x 2, E x 0.9, T_1y x 1.2 it settles near 14.6 kg for a true 12 kg). "
    "With it, the one-mode row still misfits a beam with higher modes: on the six-mode "
    "truth plant at m_K x 2, E x 0.9 the joint fit leans along the direction the row "
    "cannot tell apart (m_K -25 %, E -15 % after four moves when E's prior followed the "
    "last estimate; with the nominal E as prior, weighted x30, within -13 % / -5 %), and a "
    "model with such values tracks worse than the plant's own parameters.",
    "- The **first move**: it runs on the prior (or announced) model until the first "
    "in-move estimate is valid (about 0.3-0.5 s in); no tuning of M, eta, mu and the "
    "observer noise kept it within 4 mm at m_K x 2 on the nominal model. The in-move "
    "estimates and the m_K prior 1.2 x nominal bring it to at most 4.18 mm over the "
    "lab rig's held-out runs (8 of 264 over 4 mm, all on the six-mode plant at m_K x 2, "
    "E x 0.9); the same runs' later moves reach 2.26 mm (12 over 2 mm), where the "
    "plant's own parameters give about 2.0 mm. These misses come from the observer's "
    "third mode (with three Ritz functions its frequency is 45-80 % above the six-mode "
    "plant's): with four functions the six-mode plant passes every held-out run and "
    "the three-mode plant misses 15 instead (see 'A modal observer with four Ritz "
    "functions' below). A "
    "step-width (or mu) schedule until the first estimate does not help (see 'The first "
    "move' below). A two-mode prediction model is not done.",
    "- `rf.tune` here searches M, eta, mu and the Kalman process noise levels "
    "(`OBSERVER_NOISE`, factors 0.1-10 of the preset's), each candidate also with a rest "
    "horizon of 0.7 M (`rest_horizons`: the shorter MPC horizon deep in a rest, for "
    "Fig. 8), and each of those also gated at 0.02 x the Fig. 8 deflection "
    "(`rest_deflections`, `controller.rest_deflection`: see below), trained on both "
    "truth plants (N = 3 and N = 6) and scored on the scenario runs and the Fig. 8 runs "
    "of the training points; the held-out points and seeds are never used in the "
    "search. The score is the worst bound ratio over both. On the lab rig the gated and "
    "the ungated rest horizon tie on the training worst (0.98, the first move) and the "
    "gated one wins on the median (0.57 against 0.61); on the industrial mast they tie "
    "on both, and the search keeps the first of the two, the ungated one.",
    "- **`ControllerConfig.robust()` and the lab rig's tune result**: with the run "
    "file's adaptation the search returns robust()'s own M, eta, mu and observer noise "
    "with a rest horizon of 35 gated at 0.2 mm (candidate 0 with 0.7 M and the gate "
    "scores best on the training sample, Fig. 8 included), so the tune result is "
    "robust() plus `rest_horizon = 35`, `rest_deflection = 2e-4` and the "
    "`[controller.adaptation]` of `docs/robustness/lab_rig.toml`. The preset itself "
    "keeps the adaptation and the rest horizon off: it is row 3d of the comparisons, "
    "where every law gets the same fixed model.",
    "- **The rest horizon, gated by the deflection**: ungated, it damps Fig. 8 faster, "
    "but at the heavy, soft corner the carriage drifted under it at rest (lab rig, the "
    "run before this one: 13 held-out runs over 0.05 mm, worst 0.092 mm). The cause is "
    "the short terminal horizon's position loop, which is the more sensitive to model "
    "error: with adaptation off and the model fixed near the plant's m_K (12.5 kg for "
    "12 kg, E nominal for E x 0.9), an offset of 0.09 mm after arrival lasts 0.8 s under "
    "the horizon 35 and 0.3 s under 50; the overshooting in-move estimates at that corner "
    "(18.5, 15.6, 14.5 kg) make it a drift. `rest_deflection` uses the rest horizon only "
    "for one horizon M from a cycle whose estimated |v_1| reaches it: a deflected beam "
    "is damped by the short horizon, a quiet one is held by the full one. On the lab "
    "rig's training sample the worst rest falls from 0.054 to 0.023 mm with Fig. 8 "
    "unchanged (40 / 40, worst 0.98); held out, no rest over 0.05 mm (worst 0.024 mm "
    "over every run). Gates from 0.1 to 1 mm gave the same training figures on the lab "
    "rig; on the industrial mast a gate above the Fig. 8 settle band (1.44 mm) lost "
    "Fig. 8 runs (2 mm: 33 / 40 on the training sample), 0.58 mm did not. Tests: "
    "`rest_deflection_gates_the_rest_horizon_for_one_horizon_after_a_deflection` "
    "(bit for bit the ungated rest horizon for one horizon after a deflection, the "
    "full horizon otherwise) and the pinned corner in tests/test_robustness.py.",
    "- **N = 6 on the industrial mast**: row 3d diverges at the heavy, soft, slow corner "
    "(m_K x 2, E x 0.9, T_1y x 1.2, T_1x x 1.1) in the first move, before any estimate is "
    "valid. The industrial tune with the run file's adaptation (E estimated, E's prior "
    "x1, m_K prior at the nominal value) keeps every held-out run within the bounds, "
    "that corner included (its training sample does not reach the corner), and damps "
    "Fig. 8 in time in all 132 held-out runs (M = 160, eta = 0.97, mu = 2e-4, rest "
    "horizon 112); with the payload announced 4 of the N = 6 runs miss the scaled "
    "1.5 mm by up to 3 %.",
    "- **Cycle cost** (Criterion, `cargo bench -p rf-benches --bench closed_loop -- "
    "control_loop --measurement-time 3 --warm-up-time 1`, shared machine): the control "
    "loop of row 3d (modal Kalman observer, M = 50) 2.39 us per cycle mid-move, 2.67 us "
    "with the per-move adaptation, 2.73 us with in_motion + stiffness; a cycle that "
    "applies an estimate (`set_params` recomputes the reference and the modal "
    "observer's 51 beam models in place) 652-654 us, 22 % of t_s, up to in_motion + 1 "
    "times per move. Re-measured after the gated rest horizon (its rest-window test now "
    "a constant-time lookup, `Reference::rests_over`) against the commit before it, "
    "built and run alternately in one session on a slower day of the same VM: "
    "mid-move 3.6-3.8 us against 3.7-4.8 us, with the per-move adaptation 4.0-4.9 "
    "against 5.6-6.0 us, with in_motion + stiffness 3.8-5.0 against 4.7-6.0 us, the "
    "estimate-applying cycle 0.86-1.10 ms against 1.12-1.17 ms: not slower. "
    "`rf.simulate`'s per-cycle times on the N = 3 truth plant (paper "
    "scenario, m_K x 1.5): p50 1.4-1.5 us and p99 1.8-2.1 us with and without "
    "adaptation (measured before the observer followed the model). The update is now "
    "lazy (one horizon of the reference in the cycle that takes it, the rest as later "
    'cycles reach it): see "The estimate-applying cycle: a lazy update" below.',
    "- **The run files' trajectory**: `rf.tune` writes the machine's first study scenario "
    "as `[trajectory] source` (`paper`, the schema's default, for the lab rig; "
    "`industrial` for the mast, with its own limits), so `rackfeeder simulate "
    "--config docs/robustness/industrial_mast.toml` runs the industrial scenario, not the "
    "paper's 1.5 m moves under the lab rig's limits (which excite no estimate on a 30 m "
    "mast: 0 model updates in a run at m_K x 1.5).",
    "- Fig. 8 here: the observer starts with the controller at switch-on (as in "
    "`rackfeeder demo`); the daemon's observer runs before (idle), which the simulation "
    "does not model.",
    "",
]


def _mm(x: float) -> str:
    return f"{1e3 * x:.2f}" if x < 1.0 else "diverges"


def issue_table(workers: int | None) -> list[str]:
    p = rf.Params.lab_rig()
    paper = {"paper": rf.scenarios.paper(p)}
    motion_rest = Bounds(first_move=2e-3, later_moves=2e-3, rest=0.05e-3)
    rows = [
        ("controller 3 (M 36, eta 0.15, mu 1e-7)", CONTROLLER_3, None),
        ("row 3d (M 50, eta 0.5, mu 1e-5)", ROW_3D, None),
        ("row 3d, payload told", ROW_3D, lambda pp: p.replace(m_K=pp.m_K)),
        ("row 3d + online m_K adaptation", ADAPTIVE, None),
        (
            "row 3d + adaptation, payload announced (prior)",
            ADAPTIVE,
            lambda pp: p.replace(m_K=pp.m_K),
        ),
        ("row 3d, plant's exact parameters", ROW_3D, lambda pp: pp),
    ]
    out = [
        "| setting | meets 2.0 mm motion / 0.05 mm rest | meets 4 / 2 / 0.05 / 1 mm "
        "| bounded (< 20 mm) | median max\\|e_y\\| motion [mm] | worst [mm] |",
        "|---|---|---|---|---|---|",
    ]
    for name, c, design in rows:
        runs = evaluate(p, c, ISSUE_GRID, paper, [0], Bounds(), workers=workers, design=design)
        strict = evaluate(p, c, ISSUE_GRID, paper, [0], motion_rest, workers=workers, design=design)
        s = summary(runs)
        s2 = summary(strict)
        worst: Run = s["worst_motion"]  # type: ignore[assignment]
        out.append(
            f"| {name} | {s2['passes']} / {s2['n']} | {s['passes']} / {s['n']} "
            f"| {s['bounded']} / {s['n']} | {_mm(s['median_motion'])} "  # type: ignore[arg-type]
            f"| {_mm(worst.verdict.motion)} at {worst.where()} |"
        )
    return out


def _bin(x: float, lo: float, hi: float, n: int) -> int:
    return min(n - 1, max(0, int((x - lo) / (hi - lo) * n)))


def heat_map(runs: Sequence[Run], nm: int = 4, nt: int = 3) -> list[str]:
    """Worst score per (m_K, T_1y) cell of the box (``nm`` x ``nt`` equal bins),
    over the other factors, the scenarios and the seeds."""
    (mlo, mhi), (tlo, thi) = rf.tuning.ISSUE_BOX["m_K"], rf.tuning.ISSUE_BOX["T_1y"]
    cells: dict[tuple[int, int], float] = {}
    for r in runs:
        key = (_bin(r.factors["m_K"], mlo, mhi, nm), _bin(r.factors["T_1y"], tlo, thi, nt))
        cells[key] = max(cells.get(key, 0.0), r.verdict.score)
    tw, mw = (thi - tlo) / nt, (mhi - mlo) / nm
    head = "| m_K \\ T_1y | " + " | ".join(
        f"{tlo + j * tw:.2f}-{tlo + (j + 1) * tw:.2f}" for j in range(nt)
    )
    out = [head + " |", "|---" * (nt + 1) + "|"]
    for i in range(nm):
        row = [f"{cells[(i, j)]:.2f}" if (i, j) in cells else "" for j in range(nt)]
        out.append(f"| {mlo + i * mw:.2f}-{mlo + (i + 1) * mw:.2f} | " + " | ".join(row) + " |")
    return out


#: The plants every candidate is trained and held out on.
PLANTS = [RIG_PLANT, dataclasses.replace(RIG_PLANT, modes=6)]
#: What ``rf.tune`` searches and scores here: adaptation on, the observer noise
#: searched, both plants, the Fig. 8 runs in the score.
TUNE: dict[str, Any] = {
    "adaptive": True,
    "plants": PLANTS,
    "observer_noise": True,
    "disturbance": True,
}


def _with_modes(runs: Sequence[R], modes: int) -> list[R]:
    return [r for r in runs if r.plant.modes == modes]


def tuned_section(
    name: str,
    p: rf.Params,
    limits: rf.Limits,
    budget: int,
    workers: int | None,
    toml_path: Path,
    rest_horizons: Sequence[float] = (),
    rest_deflections: Sequence[float] = (),
) -> tuple[list[str], TuneResult]:
    t0 = time.perf_counter()
    # The adaptation settings of the machine's run file (benches/adaptation_choice.py
    # --write chooses them on the training sample); the search keeps them.
    adaptation = load_run(toml_path)["controller"].adaptation if toml_path.exists() else None
    res = tune(
        p,
        rf.tuning.ISSUE_BOX,
        limits=limits,
        budget=budget,
        workers=workers,
        adaptation=adaptation,
        rest_horizons=rest_horizons,
        rest_deflections=rest_deflections,
        **TUNE,
    )
    dt = time.perf_counter() - t0
    res.write_toml(toml_path)
    s = res.held_out_summary()
    worst: Run = s["worst_score"]  # type: ignore[assignment]
    c = res.controller
    k = c.kalman
    b = res.bounds
    scen = ", ".join(machine_scenarios(p, limits))
    out = [
        f"### {name}",
        "",
        f"Bounds (mm): first move {1e3 * b.first_move:.2f}, later moves "
        f"{1e3 * b.later_moves:.2f}, rest {1e3 * b.rest:.3f}, e_x {1e3 * b.e_x:.2f}, "
        f"bounded {1e3 * b.bounded:.1f}; Fig. 8: {1e3 * b.fig8_v_1:.3g} mm damped to 5 % "
        f"within {b.fig8_settle:.3g} s. Scenarios: {scen}.",
        "",
        f"Search: {len(res.candidates)} candidates x {res.train_runs // len(res.candidates)} "
        f"training runs = {res.train_runs} runs (N = 3 and N = 6), plus the Fig. 8 runs on the "
        f"same points; held-out {s['n']} runs; {dt:.0f} s wall clock. Chosen: M = "
        f"{c.horizon}, rest horizon {c.rest_horizon or 'off'}"
        + (f" (from \\|v_1\\| {1e3 * c.rest_deflection:.3g} mm)" if c.rest_deflection else "")
        + f", eta = {c.eta:.3g}, "
        f"mu = {c.mu:.3g}; Kalman q_y_S_ddot "
        f"{k.q_y_S_ddot:.3g}, q_v_1_ddot {k.q_v_1_ddot:.3g}, q_d {k.q_d:.3g}, "
        f"q_higher_modes {k.q_higher_modes:.3g} (written to `{toml_path}`).",
        "",
        "| held-out (N = 3 and N = 6) | value |",
        "|---|---|",
        f"| meets every bound | {s['passes']} / {s['n']} |",
        f"| bounded | {s['bounded']} / {s['n']} |",
        f"| median max\\|e_y\\| motion | {_mm(s['median_motion'])} mm |",  # type: ignore[arg-type]
        f"| worst score (1 = at a bound) | {worst.verdict.score:.2f} at {worst.where()}, "
        f"N = {worst.plant.modes} |",
        f"| worst: first / later / rest / e_x [mm] | {_mm(worst.verdict.first_move)} / "
        f"{_mm(worst.verdict.later_moves)} / {1e3 * worst.verdict.rest:.3f} / "
        f"{_mm(worst.verdict.e_x)} |",
        "",
        "Heat map: the worst held-out score (1 = at a bound) per cell of m_K and T_1y "
        "factors, over E, T_1x, the scenarios, the seeds and both plants:",
        "",
        *heat_map(res.held_out),
        "",
        "Training figures of the candidates (worst / median score over the scenario and "
        "Fig. 8 runs; q factors of the preset's q_y_S_ddot, q_v_1_ddot, q_d, q_higher_modes):",
        "",
        "| M | rest horizon | from \\|v_1\\| [mm] | eta | mu | q factors | worst | median |",
        "|---|---|---|---|---|---|---|---|",
    ]
    k0 = res.candidates[0].controller.kalman
    for cand in sorted(res.candidates, key=lambda k: (k.worst_score, k.median_score)):
        cc = cand.controller
        q = " / ".join(f"{getattr(cc.kalman, n) / getattr(k0, n):.2g}" for n in OBSERVER_NOISE)
        gate = f"{1e3 * cc.rest_deflection:.3g}" if cc.rest_horizon and cc.rest_deflection else "-"
        out.append(
            f"| {cc.horizon} | {cc.rest_horizon or 'off'} | {gate} "
            f"| {cc.eta:.3g} | {cc.mu:.2g} | {q} "
            f"| {cand.worst_score:.2f} "
            f"| {cand.median_score:.2f} |"
        )
    return out + [""], res


def _box_row(what: str, runs: Sequence[Run], bound: str) -> str:
    s = summary(runs)
    worst: Run = s["worst_score"]  # type: ignore[assignment]
    v = worst.verdict
    return (
        f"| {what} | {bound} | {s['passes']} / {s['n']} | {s['bounded']} / {s['n']} "
        f"| {_mm(s['median_motion'])} | {v.score:.2f}: {_mm(v.first_move)} / "  # type: ignore[arg-type]
        f"{_mm(v.later_moves)} / {1e3 * v.rest:.3f} / {_mm(v.e_x)} at {worst.where()} |"
    )


def _fig8_row(what: str, runs: Sequence[DisturbanceRun], bound: float) -> str:
    ok = sum(r.settling_time <= bound for r in runs)
    worst = max(runs, key=lambda r: r.settling_time)
    f = ", ".join(f"{k} x {v:.3g}" for k, v in worst.factors.items())
    t = (
        "not within the run"
        if worst.settling_time == float("inf")
        else f"{worst.settling_time:.3f} s"
    )
    times = sorted(r.settling_time for r in runs)
    return (
        f"| {what} | 5 % within {bound:.3g} s | {ok} / {len(runs)} | | "
        f"median {times[len(times) // 2]:.3f} s | {t} at {f} (seed {worst.seed}) |"
    )


def acceptance_section(
    p: rf.Params, limits: rf.Limits, res: TuneResult, workers: int | None
) -> list[str]:
    """The tuned configuration on the held-out points and seeds of ``tune``
    per plant, with the payload announced, and Fig. 8; row 3d on the same."""
    t0 = time.perf_counter()
    held = held_out_points(rf.tuning.ISSUE_BOX)
    seeds = [1, 2]
    scen = machine_scenarios(p, limits)
    b = res.bounds
    # The payload announced: 1.5 mm on the lab rig, the same share (3/4) of
    # the later-move bound on another machine.
    c_told, design_told, told = payload_told(p, res.controller, b)
    ann = {
        pl.modes: evaluate(
            p, c_told, held, scen, seeds, told, plant=pl, workers=workers, design=design_told
        )
        for pl in PLANTS
    }
    # Row 3d (the robust preset, scaled to the machine) on the same points.
    r3d = machine_controller(p, limits)
    ref = {
        pl.modes: evaluate(p, r3d, held, scen, seeds, b, plant=pl, workers=workers) for pl in PLANTS
    }
    ref8 = {pl.modes: fig8(p, r3d, held, seeds, b, plant=pl, workers=workers) for pl in PLANTS}
    mm = f"{1e3 * b.first_move:.2f} / {1e3 * b.later_moves:.2f}"
    mm_told = f"{1e3 * told.first_move:.2f} / {1e3 * told.later_moves:.2f}"
    rows = []
    for n in (3, 6):
        rows += [
            _box_row(f"N = {n}", _with_modes(res.held_out, n), mm),
            _box_row(
                f"N = {n}, payload announced per move (the adaptation's prior)", ann[n], mm_told
            ),
            _fig8_row(f"Fig. 8, N = {n}", _with_modes(res.held_out_fig8, n), b.fig8_settle),
        ]
    for n in (3, 6):
        rows += [
            _box_row(f"row 3d, N = {n}", ref[n], mm),
            _fig8_row(f"row 3d, Fig. 8, N = {n}", ref8[n], b.fig8_settle),
        ]
    return [
        "The chosen configuration on the held-out points and seeds of the tuning (corners, "
        "centre and face centres, 8 random points of seed 1; noise seeds 1 and 2), per truth "
        "plant; row 3d (`machine_controller`: the robust preset scaled to the machine, no "
        f"adaptation) on the same points. Fig. 8: v_1(0) = {1e3 * b.fig8_v_1:.3g} mm at "
        "kappa = 0.5, control on at 1 s, the first Ritz coordinate within 5 % from "
        f"{b.fig8_settle:.3g} s after switch-on ({time.perf_counter() - t0:.0f} s wall clock "
        "for the runs not in the tuning):",
        "",
        "| case | bound first / later [mm] | meets every bound | bounded | median max\\|e_y\\| "
        "motion | worst score: first / later / rest / e_x [mm] |",
        "|---|---|---|---|---|---|",
        *rows,
        "",
    ]


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--budget", type=int, default=32, help="candidates for the lab rig")
    ap.add_argument(
        "--industrial-budget", type=int, default=24, help="candidates for the industrial mast"
    )
    ap.add_argument(
        "--rest-horizons",
        default="0.7",
        help="shares of M also tried as each candidate's rest horizon (comma-separated; '' none)",
    )
    ap.add_argument(
        "--rest-deflections",
        default="0.02",
        help="shares of the Fig. 8 deflection also tried as each rest-horizon candidate's "
        "rest_deflection (comma-separated; '' none)",
    )
    ap.add_argument("--workers", type=int, default=None, help="local processes")
    ap.add_argument("--out", default="docs/robustness.md")
    args = ap.parse_args(argv)
    shares = parse_numbers("--rest-horizons", args.rest_horizons)
    deflections = parse_numbers("--rest-deflections", args.rest_deflections)
    out = Path(args.out)
    tomls = out.parent / "robustness"
    tomls.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    lines = [
        "# Robustness: one configuration over an uncertainty box",
        "",
        f"Made by `python benches/robustness.py --budget {args.budget} "
        f"--industrial-budget {args.industrial_budget} --rest-horizons {args.rest_horizons!r} "
        f"--rest-deflections {args.rest_deflections!r} "
        f"--workers {args.workers}`. "
        "Rig noise, one-sample measurement delay; the controller "
        "is given the nominal parameters and is not told the payload (except where a row "
        "says so).",
        "",
        "## The issue's table (36-machine box, paper scenario, T_1x x 1.1, seed 0, N = 3)",
        "",
        *issue_table(args.workers),
        "",
        "## `rf.tune`: held-out figures",
        "",
        "Box m_K x [0.75, 2], E x [0.9, 1.1], T_1y x [0.8, 1.2], T_1x x [0.9, 1.1]. "
        "Training: the box's corners shrunk to 80 % towards the centre and 4 random "
        "points (seed 0), noise seed 0, truth plants N = 3 and N = 6. Held out: the 16 "
        "corners, the centre and 8 face centres, 8 random points (seed 1), noise seeds 1 "
        "and 2, both plants. "
        "Bounds: see `rackfeeder.tuning.criteria` (the industrial machine's y bounds are "
        "scaled by 1.5 x its first-mode static deflection over the lab rig's).",
        "",
    ]
    machines = [
        ("Lab rig (`Params.lab_rig()`)", rf.Params.lab_rig(), rf.Limits.paper(), "lab_rig"),
        (
            "Industrial mast (`Params.industrial_mast()`, `Limits.industrial()`)",
            rf.Params.industrial_mast(),
            rf.Limits.industrial(),
            "industrial_mast",
        ),
    ]
    for name, p, limits, stem in machines:
        budget = args.budget if stem == "lab_rig" else args.industrial_budget
        sec, res = tuned_section(
            name, p, limits, budget, args.workers, tomls / f"{stem}.toml", shares, deflections
        )
        lines += sec
        lines += [
            "#### Further acceptance cases",
            "",
            *acceptance_section(p, limits, res, args.workers),
        ]
    lines += [
        f"Total wall clock {time.perf_counter() - t0:.0f} s ({args.workers or 'all'} "
        "worker processes, shared machine).",
        "",
        *NOTES,
    ]
    # The sections after the marker (other benches' write-ups) are kept.
    old = out.read_text() if out.exists() else ""
    tail = old[old.find(KEEP) :] if KEEP in old else KEEP + "\n"
    out.write_text("\n".join(lines) + "\n" + tail)
    print(out.read_text())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
