"""``lsrc evaluate``: scout policies on held-out fields (map error, hazard recall, rover
success), with paired differences against every baseline and, for a method given as several
trained runs (``--policy NAME=A.zip,B.zip``), aggregates over its runs."""

from __future__ import annotations

import json
import re
import zipfile
from pathlib import Path

from lsrc_env import __version__
from lsrc_env.cli._args import integer_at_least, number, positive
from lsrc_env.fileio import check_outputs, staged_outputs
from lsrc_env.training.evaluate import (
    ROVER_PLANS,
    SUMMARY_METRICS,
    EpisodeTrace,
    EvalSettings,
    check_observations,
    csv_text,
    episode_config,
    evaluate,
    evaluation_config,
    evaluation_planner,
    evaluation_rover_plans,
    format_aggregates,
    format_paired,
    format_summary,
    policy_labels,
    summarise,
    summary_json,
)
from lsrc_env.training.policies import is_model_path, load_policy
from lsrc_env.training.seeds import Split, episode_seeds

#: The longest rover run ``--rover-time-s`` may ask for [s]: a day of simulated driving (the
#: paper's runs take minutes); the episode's step count must stay within
#: ``limits.max_cycles``' bound.
MAX_ROVER_TIME_S = 86_400.0
#: The most episodes per policy (``--episodes``): the test split's seeds.
MAX_EPISODES = 100_000
#: The largest ``--eval-seed``: the run seeds of the test streams are 32-bit.
MAX_EVAL_SEED = 2**32 - 1
#: A method's name in ``--policy NAME=A.zip,B.zip`` and ``--trained NAME=K``.
METHOD_NAME = re.compile(r"[A-Za-z][A-Za-z0-9_.-]*")
#: What ``lsrc evaluate`` writes into ``--out``, in this order.
EVALUATION_FILES = ("evaluation.csv", "comparison.png", "summary.json")


def add_parser(sub) -> None:
    """Add ``lsrc evaluate`` to the command line's sub-parsers."""
    p = sub.add_parser("evaluate", help="scout policies on held-out fields: map error, "
                                        "hazard recall/precision, rover success")
    p.add_argument("--policy", nargs="+", required=True,
                   help="MODEL.zip (trained by train.py) or MODEL.pt (train.py --backend "
                        "torchrl), boustrophedon (the config's lanes), "
                        "boustrophedon:SPACING_M, random, route_leader (to the rover, then "
                        "along its unmapped route) or greedy_ig (greedy information gain "
                        "along the rovers' routes); several are compared on the same fields. "
                        "NAME=A.zip,B.zip,...: the trained runs (one model each) of one "
                        "method, aggregated over its runs when it has two or more (IQM and "
                        "paired differences against every built-in scout given, with "
                        "stratified-bootstrap intervals)")
    p.add_argument("--eval-seed", default=0,
                   type=integer_at_least("--eval-seed", 0, MAX_EVAL_SEED),
                   help="which stream of the split's fields (default 0): every stream is "
                        "another set of held-out fields, the same for the same seed")
    p.add_argument("--trained", nargs="+", default=[], metavar="NAME=K",
                   help="how many runs method NAME's recipe trained (the tables then say "
                        "'K trained, k shown' of the k runs given)")
    p.add_argument("--episodes", type=integer_at_least("--episodes", 1, MAX_EPISODES),
                   required=True, help="episodes (fields) per policy")
    p.add_argument("--config", default=None,
                   help="environment config: a YAML file or a shipped config's name (default: "
                        "the environment the models were trained in, from NAME.env.yaml "
                        "beside NAME.zip, else procedural); a model's observation settings "
                        "are kept on any config")
    p.add_argument("--budgets", type=positive("--budgets"), nargs="+",
                   default=[10.0, 20.0, 30.0, 40.0],
                   help="walked distances (m) at which the maps are scored (default 10 20 30 "
                        "40); the scout's budget is the largest")
    p.add_argument("--split", choices=["test", "validation"], default="test",
                   help="seed split (default test: never seen in training)")
    p.add_argument("--planner", default=None,
                   help="the rover's planner, a registered planner (default: the planner of "
                        "the rovers the models trained with, from their training config, "
                        "else potential_field)")
    p.add_argument("--rover-time-s", default=120.0,
                   type=number("--rover-time-s", f"a number of seconds in (0, "
                               f"{MAX_ROVER_TIME_S:g}]", lambda v: 0 < v <= MAX_ROVER_TIME_S),
                   help="time the rover has to reach its goals (default 120)")
    p.add_argument("--min-precision", default=0.9,
                   type=number("--min-precision", "in (0, 1]", lambda v: 0 < v <= 1),
                   help="precision target of route_recall_at_p (default 0.9)")
    p.add_argument("--rover-plans", choices=list(ROVER_PLANS), default=None,
                   help="what the scouts' route channel shows while the scout walks: line (the "
                        "rover's start-to-goals line) or live (the plans of a closed-loop rover "
                        "at its start, re-planned on the live map, as in closed-loop training); "
                        "default: what the models saw in training, else line")
    p.add_argument("--out", default="out/evaluate", help="output folder (default out/evaluate)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_evaluate)


def _load(spec: str):
    """:func:`load_policy`, a model file that is not one named in a ValueError."""
    try:
        return load_policy(spec)
    except (zipfile.BadZipFile, EOFError, KeyError, RuntimeError) as err:
        raise ValueError(f"{spec}: not a readable model file ({type(err).__name__}: "
                         f"{err})") from None


def _is_method(spec: str) -> bool:
    """Whether a ``--policy`` argument is ``NAME=A.zip,B.zip,...`` (an existing file whose
    path holds a ``=`` is a single model)."""
    return "=" in spec and not Path(spec).is_file()


def parse_policies(specs: list[str]) -> tuple[list[str], dict[str, list[str]]]:
    """The ``--policy`` arguments as single policy specs and methods.

    Returns:
        ``(singles, methods)``: the specs without ``=``, in the order given; ``{NAME: [its
        model paths]}`` for each ``NAME=A.zip,B.zip,...``.

    Raises:
        ValueError: a malformed ``NAME=PATHS`` (naming ``--policy``), a method given twice
            or a model given both alone and as a method's run.
    """
    singles: list[str] = []
    methods: dict[str, list[str]] = {}
    for spec in specs:
        if not _is_method(spec):
            singles.append(spec)
            continue
        name, _, paths = spec.partition("=")
        form = "--policy NAME=A.zip,B.zip,... (one trained model per run)"
        if not METHOD_NAME.fullmatch(name):
            raise ValueError(f"{form}: NAME must be a letter then letters, digits, '_', '.' "
                             f"or '-', got {name!r} in {spec!r}")
        if name in methods:
            raise ValueError(f"--policy: method {name!r} is given twice")
        runs = paths.split(",")
        bad = [r for r in runs if not is_model_path(r)]
        if bad:
            raise ValueError(f"{form}: every run must be a MODEL.zip or MODEL.pt path, got "
                             f"{bad[0]!r} in {spec!r}")
        methods[name] = runs
    runs = {Path(r).resolve(): name for name, paths in methods.items() for r in paths}
    for spec in singles:
        if is_model_path(spec) and Path(spec).resolve() in runs:
            raise ValueError(f"--policy: {spec} is given alone and as a run of method "
                             f"{runs[Path(spec).resolve()]!r}")
    return singles, methods


def parse_trained(specs: list[str], methods: dict[str, list[str]]) -> dict[str, int]:
    """``--trained NAME=K ...`` as ``{NAME: K}``.

    Raises:
        ValueError: malformed, a NAME that is no ``--policy NAME=...`` method, or K below
            the runs given (each naming ``--trained``).
    """
    out: dict[str, int] = {}
    for spec in specs:
        name, sep, count = spec.partition("=")
        if not sep or not count.strip().isdigit():
            raise ValueError(f"--trained must be NAME=K (K runs trained), got {spec!r}")
        if name not in methods:
            known = ", ".join(methods) or "none given"
            raise ValueError(f"--trained {spec}: {name!r} is not a method of --policy "
                             f"NAME=A.zip,B.zip,... (methods: {known})")
        if name in out:
            raise ValueError(f"--trained: method {name!r} is given twice")
        k = int(count)
        if k < len(methods[name]):
            raise ValueError(f"--trained {spec}: fewer runs trained than the "
                             f"{len(methods[name])} given in --policy")
        out[name] = k
    return out


def load_policies(specs: list[str]) -> tuple[list, list[str], dict[str, list[str]]]:
    """The policies of the ``--policy`` arguments, labelled (:func:`policy_labels`; a
    method's runs as ``NAME/<label>`` with ``method`` set to NAME).

    Returns:
        ``(policies, baselines, methods)``: the policies in the order given (a method's runs
        where the method is); the labels of the built-in scouts given (every spec but a
        ``MODEL.zip``); ``{NAME: the labels of its runs}``.
    """
    singles, methods = parse_policies(specs)
    loaded = [_load(s) for s in singles]
    for policy, label in zip(loaded, policy_labels(singles, [p.name for p in loaded])):
        policy.name = label  # a spec given twice is refused here
    baselines = [p.name for p, s in zip(loaded, singles) if not is_model_path(s)]
    runs: dict[str, list] = {}
    for name, paths in methods.items():
        runs[name] = [_load(path) for path in paths]
        for policy, label in zip(runs[name], policy_labels(paths, [p.name for p in runs[name]])):
            policy.name, policy.method = f"{name}/{label}", name
    policies, alone = [], iter(loaded)
    for spec in specs:
        policies += runs[spec.partition("=")[0]] if _is_method(spec) else [next(alone)]
    return policies, baselines, {name: [p.name for p in mine] for name, mine in runs.items()}


def cmd_evaluate(args) -> int:
    """Evaluate the policies; write evaluation.csv, comparison.png and summary.json together."""
    out = Path(args.out)
    outputs = [out / name for name in EVALUATION_FILES]
    singles, methods = parse_policies(args.policy)
    trained = parse_trained(args.trained, methods)
    # Before the episodes: they take minutes.
    check_outputs(outputs, [*singles, *(r for runs in methods.values() for r in runs)])
    policies, baselines, methods = load_policies(args.policy)
    planner = evaluation_planner(args.planner, policies)
    settings = EvalSettings(budgets_m=tuple(args.budgets), planner=planner,
                            rover_time_s=args.rover_time_s, min_precision=args.min_precision,
                            rover_plans=evaluation_rover_plans(args.rover_plans, policies))
    env_cfg, config_label = evaluation_config(args.config, policies)
    check_observations(policies, episode_config(env_cfg, settings))
    split = Split.TEST if args.split == "test" else Split.VALIDATION
    seeds = episode_seeds(split, args.episodes, run_seed=args.eval_seed)
    traces: list[EpisodeTrace] = []
    rows = evaluate(policies, env_cfg, seeds, settings, split=args.split,
                    progress=not args.no_progress, traces=traces)
    out.mkdir(parents=True, exist_ok=True)
    from lsrc_env.training.plots import plot_comparison

    meta = {"config": config_label, "split": args.split, "eval_seed": args.eval_seed,
            "episodes": args.episodes,
            "planner": planner, "rover_time_s": args.rover_time_s,
            "rover_plans": settings.rover_plans,
            "policies_given": list(args.policy),
            "methods_given": {name: list(runs) for name, runs in methods.items()},
            "version": __version__}
    summary = summary_json(rows, meta, baselines, methods, trained)
    with staged_outputs(*outputs) as (csv_tmp, png_tmp, json_tmp):
        csv_tmp.write_text(csv_text(rows), encoding="utf-8")
        plot_comparison(summarise(rows), png_tmp, SUMMARY_METRICS, traces=traces)
        json_tmp.write_text(json.dumps(summary, indent=2, allow_nan=False) + "\n",
                            encoding="utf-8")
    print(format_summary(rows))
    paired = format_paired(rows, baselines)
    if paired:
        print(paired)
    for name in summary["methods"]:
        print(format_aggregates(name, summary["methods"][name]))
    print(f"{args.episodes} {args.split} fields of stream {args.eval_seed} from "
          f"{config_label}; 95 % intervals over episodes (Wilson for rover success and the "
          f"immobilised share, t otherwise; (n): episodes where the metric is defined); "
          f"wrote {out}/evaluation.csv, comparison.png, summary.json")
    return 0
