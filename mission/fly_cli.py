"""``mission fly FILE --sitl --out DIR``: fly a mission end to end in SITL and report it.

Before anything starts, the file is validated (``mission validate``'s checks): a mission
that cannot be flown safely is refused with its reasons and exit 2, before take-off.
Then for each seed: ``mission.fly.fly_sitl`` (sitl-mock + one companion per vehicle as
real processes), a progress bar in sim time (vehicles in the air, minimum separation so
far, wall and sim time), and the report from the logs (``mission.report``) into DIR (with
``--seeds N``, into DIR/seed_S with a summary over seeds in DIR/summary.json and
summary.html; with ``--ablations``, into DIR/<variant> for the variants of ABLATIONS, with
DIR/comparison.json and comparison.html side by side and the GP's effect over the same
mission-time window in each run).

Exit codes: 0 every run completed (a safety violation is reported, not hidden: it is in
the report and the summary line, and the exit stays 0 only if no contact happened);
1 a process died or a run did not complete; 2 the mission or the command line is invalid;
3 a contact (collision) happened in some run.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

EXIT_OK, EXIT_RUN, EXIT_INVALID, EXIT_CONTACT = 0, 1, 2, 3


def add_fly_parser(sub) -> None:  # type: ignore[no-untyped-def]
    f = sub.add_parser("fly", help="fly a mission end to end in SITL (sitl-mock + companions) and report it")
    f.add_argument("file")
    f.add_argument("--sitl", action="store_true", required=True, help="fly against sitl-mock (the only target so far)")
    f.add_argument("--out", required=True, help="directory for logs, report.json and report.html")
    f.add_argument("--seed", type=int, default=1, help="seed of sensor noise and turbulence (default 1)")
    f.add_argument("--seeds", type=int, default=None, help="fly seeds SEED .. SEED+N-1 and summarize")
    f.add_argument("--gp", default=None, metavar="off|on|at=SECONDS", help="GP compensation (default: the mission's)")
    f.add_argument("--no-camera-term", action="store_true", help="fly without the camera term")
    f.add_argument("--clock", choices=("lockstep", "realtime"), default="lockstep")
    f.add_argument("--duration-s", type=float, default=None, help="sim time limit (default: schedule end + 60 s)")
    f.add_argument("--noise", choices=("on", "off"), default="on", help="the paper's sensor noise (default on)")
    f.add_argument("--wall-limit-s", type=float, default=3600.0, help="give up after this much wall time per run")
    f.add_argument("--ablations", action="store_true",
                   help="fly the ablations side by side (GP off / on / the mission's switch-on; camera term off) "
                        "into DIR/<variant>, with DIR/comparison.json and comparison.html")
    f.set_defaults(func=cmd_fly)


def _progress_bar(total_s: float):  # type: ignore[no-untyped-def]
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    prog = Progress(TextColumn("[bold]mission[/] {task.fields[sim]:>7.1f} s sim"), BarColumn(),
                    TextColumn("{task.fields[air]} in the air  min sep {task.fields[sep]}"),
                    TimeElapsedColumn(), transient=False)
    task = prog.add_task("fly", total=total_s, sim=0.0, air=0, sep="-")

    def update(state: dict) -> None:
        sep = state["min_sep_m"]
        prog.update(task, total=state["duration_s"], completed=state["sim_t"] or 0.0, sim=state["sim_t"] or 0.0, air=state["in_air"],
                    sep="-" if not math.isfinite(sep) else f"{sep:.2f} m")
    return prog, update


def _separation_line(rep: dict, safety_m: float) -> str:
    if rep.get("min_separation_m") is None:
        return "one vehicle (no separation)"
    return (f"min separation {rep['min_separation_m']:.2f} m ({rep['min_separation_pair']}), contacts {rep['contacts']}, "
            f"below {safety_m:g} m for {rep['safety_violations_s']:.2f} s")


def cmd_fly(args: argparse.Namespace) -> int:
    from companion.config import ConfigError, parse_gp_mode
    from mission.cli import _err, _load_valid, _out
    from mission.fly import FlyError, FlyOptions, fly_sitl

    mission, _ = _load_valid(args.file, notes=True)  # MissionError -> exit 2 with the issues, before anything flies
    if args.gp is not None:
        try:
            parse_gp_mode(args.gp)
        except ConfigError as exc:
            _err(f"mission fly: {exc}")
            return EXIT_INVALID
    seeds = [args.seed] if args.seeds is None else list(range(args.seed, args.seed + args.seeds))
    if args.seeds is not None and args.seeds < 1:
        _err("mission fly: --seeds must be >= 1")
        return EXIT_INVALID
    if args.ablations and (args.seeds or 1) > 1:
        _err("mission fly: --ablations flies one seed; give --seed, not --seeds")
        return EXIT_INVALID
    out = Path(args.out)
    reports = []
    worst = EXIT_OK
    if args.ablations:
        runs = [(name, seeds[0], gp, camera) for name, gp, camera in ABLATIONS]
    else:
        runs = [(None if len(seeds) == 1 else f"seed_{seed}", seed, args.gp, not args.no_camera_term) for seed in seeds]
    labelled = []
    for name, seed, gp, camera in runs:
        run_dir = out if name is None else out / name
        if args.ablations:
            gp_text = gp or "the mission's switch-on"
            _out(f"ablation {name}: gp {gp_text}, camera term {'on' if camera else 'off'}")
        opt = FlyOptions(Path(args.file), run_dir, seed=seed, noise=args.noise, gp=gp, camera=camera,
                         duration_s=args.duration_s, wall_limit_s=args.wall_limit_s, clock=args.clock)
        total = args.duration_s or (mission.end_s + 60.0)
        prog, update = _progress_bar(total)
        try:
            with prog:
                res = fly_sitl(opt, progress=update)
        except FlyError as exc:
            _err(f"mission fly: seed {seed}: {exc}")
            return EXIT_RUN
        if res.died:
            _err(f"mission fly: seed {seed}: run did not complete: {', '.join(res.died)}")
            worst = max(worst, EXIT_RUN)
            continue
        from mission.report import write_report
        rep = write_report(run_dir, Path(args.file), seed=seed, wall_time_s=res.wall_time_s)
        reports.append(rep)
        labelled.append((name or f"seed {seed}", rep, f"{name}/report.html" if name else "report.html"))
        _out(f"seed {seed}: {_separation_line(rep, mission.controller.safety_distance_m)}, "
             f"hops on time {rep['hops_on_time']}/{rep['hops_total']}, "
             f"touchdowns above 2 m/s {rep['hard_touchdowns']} (fastest {rep['max_touchdown_speed_m_s']:.1f} m/s), "
             f"wall {res.wall_time_s:.0f} s; "
             f"report {run_dir / 'report.html'}")
        if rep["contacts"]:
            worst = max(worst, EXIT_CONTACT)
    from mission.report_html import write_comparison_html, write_summary_html
    if args.ablations and reports:
        from mission.report import ablation_effects
        effects = ablation_effects({label: rep for label, rep, _ in labelled})
        (out / "comparison.json").write_text(json.dumps({"runs": [label for label, _, _ in labelled],
                                                         "effects": effects}, indent=2))
        write_comparison_html(labelled, out / "comparison.html", effects)
        for line in _effect_lines(effects):
            _out(line)
        _out(f"ablations side by side: {out / 'comparison.html'}")
    elif len(seeds) > 1 and reports:
        from mission.report import summarize
        summary = summarize(reports)
        (out / "summary.json").write_text(json.dumps(summary, indent=2))
        write_summary_html(summary, out / "summary.html", [link for _, _, link in labelled])
        _out(f"summary of {len(reports)} seeds: {out / 'summary.json'}, {out / 'summary.html'}")
    return worst


ABLATIONS = (("gp_off", "off", True), ("gp_on", "on", True), ("gp_mission", None, True),
             ("camera_off", None, False))
"""(directory, --gp, camera term) of ``--ablations``: GP off, on from the start, on at the
mission's ``gp.switch_on_s`` (the paper's 80 s), and that last with the camera term off."""


def _effect_lines(effects: dict) -> list[str]:
    lines = []
    for key, e in effects.items():
        if e.get("cut") is not None:
            lines.append(f"{key}: {e['without']:.3f} -> {e['with']:.3f} ({100 * e['cut']:+.0f} % cut) {e['what']}")
    return lines


def main() -> int:  # pragma: no cover - `mission fly` is the entry point
    from mission.cli import main as mission_main
    return mission_main(["fly", *sys.argv[1:]])
