"""``mission fly FILE --sitl|--harness --out DIR``: fly a mission end to end and report it.

Before anything starts, the file is validated (``mission validate``'s checks): a mission
that cannot be flown safely is refused with its reasons and exit 2, before take-off.
Then for each seed: ``mission.fly.fly_sitl`` (``--sitl``: sitl-mock + one companion per
vehicle as real processes) or ``harness.run_mission`` (``--harness``: the same mock models
and companion agents stepped in one process, no MAVLink; ``harness/run.py`` lists how it
differs from SITL), a progress bar in sim time (vehicles in the air, minimum separation so
far, wall and sim time), and the report from the logs (``mission.report``) into DIR (with
``--seeds N``, into DIR/seed_S with a summary over seeds in DIR/summary.json and
summary.html; with ``--ablations``, into DIR/<variant> for the variants of ABLATIONS, with
DIR/comparison.json and comparison.html side by side and the GP's effect over the same
mission-time window in each run). ``--jobs J`` flies J runs at once, each in its own
process (one status line per finished run instead of the progress bar); the summary is
rewritten after each run, so an interrupted sweep keeps the seeds it finished.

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
from dataclasses import dataclass
from pathlib import Path

EXIT_OK, EXIT_RUN, EXIT_INVALID, EXIT_CONTACT = 0, 1, 2, 3


def add_fly_parser(sub) -> None:  # type: ignore[no-untyped-def]
    f = sub.add_parser("fly", help="fly a mission end to end in SITL (sitl-mock + companions) and report it")
    f.add_argument("file")
    target = f.add_mutually_exclusive_group(required=True)
    target.add_argument("--sitl", action="store_true", help="fly against sitl-mock and companions as real processes")
    target.add_argument("--harness", action="store_true",
                        help="fly in one process on the mock's models with the companions' agents (no MAVLink)")
    f.add_argument("--out", required=True, help="directory for logs, report.json and report.html")
    f.add_argument("--seed", type=int, default=1, help="seed of sensor noise and turbulence (default 1)")
    f.add_argument("--seeds", type=int, default=None, help="fly seeds SEED .. SEED+N-1 and summarize")
    f.add_argument("--gp", default=None, metavar="off|on|at=SECONDS", help="GP compensation (default: the mission's)")
    f.add_argument("--no-camera-term", action="store_true", help="fly without the camera term")
    f.add_argument("--clock", choices=("lockstep", "realtime"), default="lockstep")
    f.add_argument("--duration-s", type=float, default=None, help="sim time limit (default: schedule end + 60 s)")
    f.add_argument("--noise", choices=("on", "off"), default="on", help="the paper's sensor noise (default on)")
    f.add_argument("--wall-limit-s", type=float, default=3600.0, help="give up after this much wall time per run")
    f.add_argument("--jobs", type=int, default=1, help="runs flown at once, each in its own process (default 1)")
    f.add_argument("--ablations", action="store_true",
                   help="fly the ablations side by side (GP off / on / the mission's switch-on; camera term off) "
                        "into DIR/<variant>, with DIR/comparison.json and comparison.html")
    f.add_argument("--signing-key", default=None, metavar="FILE|HEX",
                   help="--sitl: MAVLink 2 signing of every link (mock, companions, their swarm bus, the upload); "
                        "the processes get a key file or descriptor, never the key: with HEX, an in-memory file "
                        "they inherit (/dev/fd/N; no file on disk, nothing left if mission is killed)")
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
    """``mission fly``; with --signing-key HEX the children read the key from a descriptor
    they inherit (mission.fly.FlyOptions.signing_key), never from a file."""
    from companion.link.signing import SigningKeyError, parse_signing_key
    from mission.cli import _err

    if args.signing_key is None:
        return _cmd_fly(args, None)
    if args.harness:
        _err("mission fly: --signing-key signs MAVLink links; --harness has none (use --sitl)")
        return EXIT_INVALID
    try:
        key = parse_signing_key(args.signing_key)
    except SigningKeyError as exc:
        _err(f"mission fly: {exc}")
        return EXIT_INVALID
    given = Path(args.signing_key)
    if given.is_file():
        return _cmd_fly(args, given.resolve())
    return _cmd_fly(args, None, key)


def _cmd_fly(args: argparse.Namespace, signing_key_file: Path | None, signing_key=None) -> int:  # type: ignore[no-untyped-def]
    from companion.config import ConfigError, parse_gp_mode
    from mission.cli import _err, _load_valid, _out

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
    if args.jobs < 1:
        _err("mission fly: --jobs must be >= 1")
        return EXIT_INVALID
    if args.harness and args.clock != "lockstep":
        _err("mission fly: --harness steps the world itself (lockstep); --clock realtime needs --sitl")
        return EXIT_INVALID
    out = Path(args.out)
    if args.ablations:
        runs = [(name, seeds[0], gp, camera) for name, gp, camera in ABLATIONS]
    else:
        runs = [(None if len(seeds) == 1 else f"seed_{seed}", seed, args.gp, not args.no_camera_term) for seed in seeds]
    total = args.duration_s or (mission.end_s + 60.0)
    jobs = [RunJob("harness" if args.harness else "sitl", Path(args.file), out if name is None else out / name,
                   seed, args.noise, gp, camera, args.duration_s, args.wall_limit_s, args.clock, signing_key_file,
                   signing_key)
            for name, seed, gp, camera in runs]
    done: dict[int, tuple[str, dict, str]] = {}  # job index -> (label, report, link): listed in the runs' order
    worst = EXIT_OK

    def finished(k: int, name: str | None, job: RunJob, outcome: RunOutcome) -> None:
        nonlocal worst
        if outcome.error is not None:
            _err(f"mission fly: seed {job.seed}: {outcome.error}")
            worst = max(worst, EXIT_RUN)
            return
        rep = outcome.report
        done[k] = (name or f"seed {job.seed}", rep, f"{name}/report.html" if name else "report.html")
        _out(f"{name + ' ' if args.ablations else ''}seed {job.seed}: "
             f"{_separation_line(rep, mission.controller.safety_distance_m)}, "
             f"hops on time {rep['hops_on_time']}/{rep['hops_total']}, "
             f"touchdowns above 2 m/s {rep['hard_touchdowns']} (fastest {rep['max_touchdown_speed_m_s']:.1f} m/s), "
             f"wall {outcome.wall_time_s:.0f} s; "
             f"report {job.run_dir / 'report.html'}")
        if rep["contacts"]:
            worst = max(worst, EXIT_CONTACT)
        if len(seeds) > 1 and not args.ablations:
            _write_summary(out, [done[i] for i in sorted(done)])

    if args.jobs == 1:
        for k, ((name, *_), job) in enumerate(zip(runs, jobs)):
            if args.ablations:
                _out(f"ablation {name}: gp {job.gp or 'the mission' + chr(39) + 's switch-on'}, "
                     f"camera term {'on' if job.camera else 'off'}")
            prog, update = _progress_bar(total)
            with prog:
                outcome = fly_one(job, progress=update)
            if outcome.fatal:
                _err(f"mission fly: seed {job.seed}: {outcome.error}")
                return EXIT_RUN
            finished(k, name, job, outcome)
    else:
        from concurrent.futures import ProcessPoolExecutor, as_completed
        with ProcessPoolExecutor(max_workers=args.jobs) as pool:
            futures = {pool.submit(fly_one, job): (k, name, job) for k, ((name, *_), job) in enumerate(zip(runs, jobs))}
            for fut in as_completed(futures):
                finished(*futures[fut], fut.result())
    labelled = [done[i] for i in sorted(done)]
    reports = [rep for _, rep, _ in labelled]
    from mission.report_html import write_comparison_html
    if args.ablations and reports:
        from mission.report_runs import ablation_effects
        effects = ablation_effects({label: rep for label, rep, _ in labelled})
        (out / "comparison.json").write_text(json.dumps({"runs": [label for label, _, _ in labelled],
                                                         "effects": effects}, indent=2))
        write_comparison_html(labelled, out / "comparison.html", effects)
        for line in _effect_lines(effects):
            _out(line)
        _out(f"ablations side by side: {out / 'comparison.html'}")
    elif len(seeds) > 1 and reports:
        _out(f"summary of {len(reports)} seeds: {out / 'summary.json'}, {out / 'summary.html'}")
    return worst


def _write_summary(out: Path, labelled: list[tuple[str, dict, str]]) -> None:
    from mission.report_runs import summarize
    from mission.report_html import write_summary_html

    summary = summarize([rep for _, rep, _ in labelled])
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    write_summary_html(summary, out / "summary.html", [link for _, _, link in labelled])


@dataclass(frozen=True)
class RunJob:
    """One run of ``mission fly``: which engine, where, and the mission's variant."""

    engine: str  # "sitl" | "harness"
    mission_file: Path
    run_dir: Path
    seed: int
    noise: str
    gp: str | None
    camera: bool
    duration_s: float | None
    wall_limit_s: float
    clock: str
    signing_key_file: Path | None = None
    """A file holding the MAVLink 2 key, passed to every process of the run (never the key)."""
    signing_key: object | None = None
    """The key itself (a SigningKey, from --signing-key HEX): fly_sitl hands it to the processes
    as an inherited descriptor."""


@dataclass
class RunOutcome:
    report: dict | None = None
    wall_time_s: float | None = None
    error: str | None = None
    fatal: bool = False  # the runner itself failed (not the flight): stop the sweep


def fly_one(job: RunJob, progress=None) -> RunOutcome:  # type: ignore[no-untyped-def]
    """Fly one run and write its report (a top-level function: ``--jobs`` runs it in worker processes)."""
    from mission.report import write_report

    if job.engine == "harness":
        from harness.run import HarnessError, run_mission

        total = job.duration_s
        tick = None if progress is None else (
            lambda sim_s: progress({"sim_t": sim_s, "duration_s": total or sim_s, "in_air": "-", "min_sep_m": math.inf}))
        try:
            res = run_mission(job.mission_file, job.seed, gp_mode=job.gp, camera=job.camera, duration_s=job.duration_s,
                              noise=job.noise == "on", out_dir=job.run_dir, progress=tick)
        except HarnessError as exc:
            return RunOutcome(error=str(exc), fatal=True)
        wall = res.wall_time_s
    else:
        from mission.fly import FlyError, FlyOptions, fly_sitl

        opt = FlyOptions(job.mission_file, job.run_dir, seed=job.seed, noise=job.noise, gp=job.gp, camera=job.camera,
                         duration_s=job.duration_s, wall_limit_s=job.wall_limit_s, clock=job.clock,
                         signing_key_file=job.signing_key_file, signing_key=job.signing_key)
        try:
            res = fly_sitl(opt, progress=progress)
        except FlyError as exc:
            return RunOutcome(error=str(exc), fatal=True)
        if res.died:
            return RunOutcome(error=f"run did not complete: {', '.join(res.died)}", wall_time_s=res.wall_time_s)
        wall = res.wall_time_s
    rep = write_report(job.run_dir, job.mission_file, seed=job.seed, wall_time_s=wall)
    return RunOutcome(report=rep, wall_time_s=wall)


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
