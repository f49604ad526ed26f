"""``lsrc train-rllib``: multi-agent PPO on RLlib over the parallel env, on this machine or a
Ray cluster (:mod:`lsrc_env.training.rllib`; ``train.py --backend rllib`` is the same)."""

from __future__ import annotations

import argparse

from lsrc_env.cli._args import CLIError, integer_at_least, number

__all__ = ["add_parser", "cmd_train_rllib", "settings_from_args"]


def _layers(text: str) -> tuple[int, ...]:
    """argparse type: comma-separated hidden layer sizes, e.g. ``128,128``."""
    try:
        sizes = tuple(int(t) for t in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"--hiddens must be comma-separated integers, got "
                                         f"{text!r}") from None
    if not 1 <= len(sizes) <= 6 or min(sizes) < 1:
        raise argparse.ArgumentTypeError(f"--hiddens must be 1 to 6 sizes >= 1, got {text!r}")
    return sizes


def add_parser(sub) -> None:
    """Add ``lsrc train-rllib`` to the command line's sub-parsers."""
    p = sub.add_parser(
        "train-rllib", help="multi-agent PPO (RLlib) over scout_rover_v0, locally or on a Ray "
                            "cluster",
        description="Train scout and rover policies with RLlib's PPO on the parallel env "
                    "(one policy per role, or one shared policy on the shared observation "
                    "layout) until --timesteps env steps. Writes OUT/settings.json, "
                    "OUT/progress.csv, OUT/checkpoints/step_N/ and OUT/final/ (RLlib "
                    "checkpoints, each renamed into place when complete). With --ray-address "
                    "or RAY_ADDRESS set it runs on that cluster, else on a local instance.")
    p.add_argument("--config", default="white_sands",
                   help="environment config: a YAML file or a shipped config's name (default "
                        "white_sands)")
    p.add_argument("--max-cycles", type=integer_at_least("--max-cycles", 1), default=None,
                   help="episode length in env steps (default: the config's)")
    p.add_argument("--n-scouts", type=integer_at_least("--n-scouts", 0), default=None,
                   help="number of scouts (default: the config's)")
    p.add_argument("--n-rovers", type=integer_at_least("--n-rovers", 0), default=None,
                   help="number of rovers (default: the config's)")
    p.add_argument("--goals", choices=("every", "allocated"), default=None,
                   help="every: each rover visits every target; allocated: the targets split "
                        "among the rovers at reset by risk-weighted path cost (the team "
                        "mission's allocation; science.goal_assignment); default: the "
                        "config's")
    p.add_argument("--policies", choices=("per_role", "shared"), default="per_role",
                   help="per_role: a scout policy and a rover policy; shared: one policy for "
                        "every agent on the shared observation layout (default per_role)")
    p.add_argument("--timesteps", type=integer_at_least("--timesteps", 1), default=100_000,
                   help="env steps to sample (default 100000)")
    p.add_argument("--env-runners", type=integer_at_least("--env-runners", 0), default=0,
                   help="sampling processes (Ray actors, one CPU each); 0 samples in this "
                        "process (default 0)")
    p.add_argument("--envs-per-runner", type=integer_at_least("--envs-per-runner", 1),
                   default=1, help="env copies per runner (default 1)")
    p.add_argument("--vectorization", choices=("sync", "batched"), default="sync",
                   help="how a runner steps its env copies: sync (RLlib's separate envs) or "
                        "batched (one batch of fields, lsrc_env.training.rllib_vector; the "
                        "same episodes) (default sync)")
    p.add_argument("--batch-size", type=integer_at_least("--batch-size", 1), default=4000,
                   help="env steps per training iteration (default 4000)")
    p.add_argument("--minibatch-size", type=integer_at_least("--minibatch-size", 1),
                   default=256, help="SGD minibatch (default 256)")
    p.add_argument("--epochs", type=integer_at_least("--epochs", 1), default=10,
                   help="SGD passes per batch (default 10)")
    p.add_argument("--lr", type=number("--lr", "a number in (0, 1]", lambda v: 0 < v <= 1),
                   default=3e-4, help="learning rate (default 3e-4)")
    p.add_argument("--entropy-coeff", type=number("--entropy-coeff", "a number in [0, 1]",
                                                  lambda v: 0 <= v <= 1),
                   default=0.0, help="PPO's entropy bonus (default 0)")
    p.add_argument("--gamma", type=number("--gamma", "a number in (0, 1]",
                                          lambda v: 0 < v <= 1),
                   default=0.99, help="discount, of every policy (RLlib's GAE takes one) "
                                      "(default 0.99)")
    p.add_argument("--hiddens", type=_layers, default=(128, 128),
                   help="hidden layer sizes, comma-separated (default 128,128)")
    p.add_argument("--seed", type=integer_at_least("--seed", 0), default=0,
                   help="algorithm seed (default 0)")
    p.add_argument("--checkpoint-every", type=integer_at_least("--checkpoint-every", 1),
                   default=None, help="a checkpoint every N env steps (default: final only)")
    p.add_argument("--time-limit", type=number("--time-limit", "a number of seconds > 0",
                                               lambda v: v > 0), default=None,
                   help="stop after the first iteration past this many seconds of wall "
                        "time, with the final checkpoint (default: run to --timesteps)")
    p.add_argument("--out", default="out/train_rllib",
                   help="output folder on this machine (default out/train_rllib)")
    p.add_argument("--ray-address", default=None,
                   help="a running Ray cluster, e.g. auto or ray://HEAD:10001 (default: "
                        "RAY_ADDRESS if set, else a local instance)")
    p.add_argument("--num-cpus", type=integer_at_least("--num-cpus", 1), default=None,
                   help="CPUs of a local instance (default: all)")
    p.add_argument("--quiet", action="store_true", help="no line per training iteration")
    p.set_defaults(func=cmd_train_rllib)


def settings_from_args(args: argparse.Namespace):
    """The :class:`~lsrc_env.training.rllib.RLlibSettings` of parsed arguments."""
    from lsrc_env.training.rllib import RLlibSettings

    env = {"config": args.config}
    for key in ("max_cycles", "n_scouts", "n_rovers"):
        if getattr(args, key) is not None:
            env[key] = getattr(args, key)
    if args.goals is not None:
        env["overrides"] = {"science": {"goal_assignment": args.goals}}
    return RLlibSettings(
        env=env, policies=args.policies, total_timesteps=args.timesteps,
        num_env_runners=args.env_runners, num_envs_per_env_runner=args.envs_per_runner,
        vectorization=args.vectorization,
        train_batch_size=args.batch_size, minibatch_size=args.minibatch_size,
        num_epochs=args.epochs, lr=args.lr, gamma=args.gamma, entropy_coeff=args.entropy_coeff,
        hiddens=args.hiddens, seed=args.seed,
        checkpoint_every_steps=args.checkpoint_every, time_limit_s=args.time_limit,
        out_dir=args.out,
        ray_address=args.ray_address, num_cpus=args.num_cpus)


def cmd_train_rllib(args: argparse.Namespace) -> int:
    """Validate the settings and the env config, then train (:func:`train`)."""
    from lsrc_env.training.rllib import resolved_env_config, train

    settings = settings_from_args(args)
    resolved_env_config(settings)  # a bad config fails before Ray's slow import
    try:
        import ray.rllib  # noqa: F401
    except ImportError:
        raise CLIError("train-rllib needs RLlib: pip install 'lsrc_env[ray]'") from None

    result = train(settings, log=None if args.quiet else print)
    print(f"{result.timesteps} env steps in {result.iterations} iterations, "
          f"{result.wall_s:.0f} s -> {result.checkpoint}")
    return 0

