"""``lsrc evaluate-team``: trained teams (RLlib checkpoints) against the heuristic team on
held-out fields of the team config (:mod:`lsrc_env.training.team_eval`)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from lsrc_env.cli._args import CLIError, integer_at_least

__all__ = ["DEADLINE_FILES", "TEAM_FILES", "add_parser", "cmd_evaluate_team", "parse_teams"]

#: What ``lsrc evaluate-team`` writes into ``--out``, in this order.
TEAM_FILES = ("team_evaluation.csv", "team_comparison.png", "team_summary.json")

#: What it writes into ``--out`` beside one ``cycles_N/`` folder of :data:`TEAM_FILES` per
#: value when ``--max-cycles`` is given several episode ends.
DEADLINE_FILES = ("team_deadlines.json", "team_deadlines.png")


def add_parser(sub) -> None:
    """Add ``lsrc evaluate-team`` to the command line's sub-parsers."""
    from lsrc_env.training.team_eval import GOAL_MODES

    p = sub.add_parser(
        "evaluate-team", help="trained teams against the heuristic team on held-out fields",
        description="Play every team on the same held-out fields of a team config: the "
                    "heuristic team (boustrophedon strips, closed-loop planner rovers; one "
                    "per --planners entry) and each trained team (--team NAME=CHECKPOINT,... "
                    "from lsrc train-rllib). Prints targets reached and rovers immobilised "
                    "per team, paired differences on the same fields, and for a team of "
                    "several trained runs their IQM and stratified-bootstrap intervals; "
                    "writes OUT/team_evaluation.csv, team_comparison.png and "
                    "team_summary.json together.")
    p.add_argument("--config", default="team",
                   help="team config: a YAML file or a shipped config's name (default team)")
    p.add_argument("--team", nargs="*", default=[], metavar="NAME=CKPT[,CKPT...]",
                   help="a trained team: RLlib checkpoint folders of lsrc train-rllib (its "
                        "final/ or checkpoints/step_N/), one per trained run")
    p.add_argument("--planners", nargs="*", default=["grid", "naive"],
                   help="one heuristic team per entry: a planner, optionally with the "
                        "rovers' hold mode, PLANNER[:unknown|deadline|never] (deadline: hold "
                        "before unknown ground only while the rest of the plan fits before "
                        "the episode's end; never: drive from the first step) (default grid "
                        "naive: the config's mission.closed_loop.hold)")
    p.add_argument("--goals", choices=list(GOAL_MODES), default="allocated",
                   help="every: each rover to every goal in the env's order; allocated: "
                        "the goals split among the rovers by risk-weighted path cost at the "
                        "start, as the env splits them with science.goal_assignment "
                        "allocated (lsrc train-rllib --goals allocated) (default allocated)")
    p.add_argument("--scouts", choices=["own", "still", "boustrophedon"], default="own",
                   help="whose scouts walk with a trained team's rovers: own (its scout "
                        "policy), still (standing at their starts) or boustrophedon (the "
                        "heuristic team's strips) (default own)")
    p.add_argument("--episodes", type=integer_at_least("--episodes", 1, 10_000),
                   required=True, help="fields per team")
    p.add_argument("--split", choices=["test", "validation"], default="test",
                   help="seed split (default test: never seen in training)")
    p.add_argument("--eval-seed", type=integer_at_least("--eval-seed", 0, 2**31 - 1),
                   default=0, help="which stream of the split's fields (default 0)")
    p.add_argument("--max-cycles", type=integer_at_least("--max-cycles", 1), nargs="+",
                   default=None, metavar="N",
                   help="episode length in env steps, the mission's time limit (default: the "
                        "config's); several values play every team once per value, each into "
                        "OUT/cycles_N/, and write OUT/team_deadlines.json and .png: targets "
                        "and immobilisations against the time limit")
    p.add_argument("--trained", nargs="*", default=[], metavar="NAME=K",
                   help="how many runs team NAME's recipe trained (the tables then say "
                        "'K trained, k shown')")
    p.add_argument("--out", default="out/evaluate_team",
                   help="output folder (default out/evaluate_team)")
    p.add_argument("--no-progress", action="store_true", help="no line per field")
    p.set_defaults(func=cmd_evaluate_team)


def parse_teams(specs: list[str]) -> dict[str, list[Path]]:
    """``--team NAME=A,B ...`` as ``{NAME: [A, B]}`` (checked: NAME given once, every
    folder a checkpoint of ``lsrc train-rllib``).

    Raises:
        CLIError: a malformed spec, a name given twice or a heuristic's name, a folder that
            is not such a checkpoint (naming it).
    """
    from lsrc_env.training.rllib import POLICIES_FILE

    teams: dict[str, list[Path]] = {}
    for spec in specs:
        name, sep, paths = spec.partition("=")
        if not sep or not name or not paths:
            raise CLIError(f"--team must be NAME=CHECKPOINT[,CHECKPOINT...], got {spec!r}")
        if name in teams:
            raise CLIError(f"--team: {name!r} is given twice")
        if name.startswith("heuristic_"):
            raise CLIError(f"--team: {name!r} is a heuristic team's label; choose another name")
        folders = [Path(p) for p in paths.split(",") if p]
        for f in folders:
            if not (f / POLICIES_FILE).is_file():
                raise CLIError(f"--team {name}: {f} is not a checkpoint of lsrc train-rllib "
                               f"(no {POLICIES_FILE}; give its final/ or checkpoints/step_N/)")
        teams[name] = folders
    return teams


def _labels(teams: dict[str, list[Path]]) -> dict[str, list[str]]:
    return {name: [name] if len(f) == 1 else [f"{name}_{i + 1}" for i in range(len(f))]
            for name, f in teams.items()}


def cmd_evaluate_team(args: argparse.Namespace) -> int:
    """Play the teams; write the CSV, the figure and the summary together."""
    from lsrc_env import __version__
    from lsrc_env.cli.evaluate import parse_trained
    from lsrc_env.fileio import check_outputs, staged_outputs
    from lsrc_env.missions.config import load_mission
    from lsrc_env.training.seeds import Split, episode_seeds
    from lsrc_env.training.team_eval import (
        csv_text,
        evaluate_teams,
        format_team_tables,
        heuristic_label,
        heuristic_spec,
        team_summary,
    )

    out = Path(args.out)
    cycles = [None] if args.max_cycles is None else list(args.max_cycles)
    if len(set(cycles)) != len(cycles):
        raise CLIError(f"--max-cycles: a value is given twice ({' '.join(map(str, cycles))})")
    several = len(cycles) > 1
    folders = {c: out / f"cycles_{c}" if several else out for c in cycles}
    outputs = [f / name for f in folders.values() for name in TEAM_FILES]
    if several:
        outputs += [out / name for name in DEADLINE_FILES]
    teams = parse_teams(args.team)
    labels = _labels(teams)
    trained = parse_trained(args.trained, labels)
    if not teams and not args.planners:
        raise CLIError("nothing to evaluate: give --team or --planners")
    env_cfg, mission = load_mission(args.config)
    if len(env_cfg.rovers) < 1:
        raise CLIError(f"config {args.config} has no rover")
    from lsrc_env.planning.base import available_planners

    for spec in args.planners:
        try:
            planner, _ = heuristic_spec(spec)
        except ValueError as e:
            raise CLIError(f"--planners: {e}") from None
        if planner not in available_planners():
            raise CLIError(f"--planners: unknown planner {planner!r}; known: "
                           f"{', '.join(available_planners())}")
    heuristics = [heuristic_label(p) for p in args.planners]
    if len(set(heuristics)) != len(heuristics):
        raise CLIError(f"--planners: a heuristic team is given twice ({' '.join(args.planners)})")
    check_outputs(outputs, [p for f in teams.values() for p in f])
    from lsrc_env.training.rllib import TeamPolicy

    learned = {label: TeamPolicy.from_checkpoint(p) for name, folders in teams.items()
               for label, p in zip(labels[name], folders)}
    split = Split.TEST if args.split == "test" else Split.VALIDATION
    seeds = episode_seeds(split, args.episodes, run_seed=args.eval_seed)
    from lsrc_env.training.plots import plot_team_comparison

    summaries = {}
    for c in cycles:
        if several and not args.no_progress:
            print(f"--max-cycles {c}:")
        rows = evaluate_teams(env_cfg, mission, seeds, list(args.planners), learned,
                              args.goals, c, progress=None if args.no_progress else print,
                              scouts=args.scouts)
        meta = {"config": args.config, "split": args.split, "eval_seed": args.eval_seed,
                "episodes": args.episodes, "goals": args.goals, "max_cycles": c,
                "scouts": args.scouts,
                "teams_given": {n: [str(p) for p in f] for n, f in teams.items()},
                "version": __version__}
        summary = team_summary(rows, meta, heuristics, labels, trained)
        folder = folders[c]
        folder.mkdir(parents=True, exist_ok=True)
        with staged_outputs(*[folder / n for n in TEAM_FILES]) as (csv_tmp, png_tmp, json_tmp):
            csv_tmp.write_text(csv_text(rows), encoding="utf-8")
            plot_team_comparison(summary, png_tmp)
            json_tmp.write_text(json.dumps(summary, indent=2, allow_nan=False) + "\n",
                                encoding="utf-8")
        if not several:
            print(format_team_tables(summary))
        summaries[c] = summary
    done = ([f"{folders[c]}/{{{','.join(TEAM_FILES)}}}" for c in cycles] if several
            else [f"{out}/{', '.join(TEAM_FILES)}"])
    if several:
        from lsrc_env.training.plots import plot_team_deadlines
        from lsrc_env.training.team_eval import deadline_curve, format_deadline_table

        dt = env_cfg.limits.dt_s
        curve = deadline_curve({c * dt: summaries[c] for c in cycles})
        with staged_outputs(*[out / n for n in DEADLINE_FILES]) as (json_tmp, png_tmp):
            json_tmp.write_text(json.dumps(curve, indent=2, allow_nan=False) + "\n",
                                encoding="utf-8")
            plot_team_deadlines(curve, png_tmp)
        print(format_deadline_table(curve))
        done.append(f"{out}/{{{','.join(DEADLINE_FILES)}}}")
    print(f"{args.episodes} {args.split} fields of stream {args.eval_seed} from {args.config}, "
          f"goals {args.goals}; wrote {', '.join(done)}")
    return 0
