"""Make the dependency lock, and check an installed environment against it.

``lock``: resolves ``.[all]`` (every extra) plus the build backend (setuptools, wheel) and
pip itself in a throw-away venv with ``pip install --dry-run --report`` and writes exact
pins with the sha256 of the wheel pip picked. pip is used, not uv or poetry, because it
is what finds the CPU build of torch on this machine's disk. The versions already in the
lock are kept (passed as constraints), so running it again gives the same lock and a new
requirement adds only what it needs; ``--upgrade`` drops them and takes the newest
releases uploaded before ``--uploaded-prior-to``. The date alone does not make a re-run
reproducible: an index can list a release days after its recorded upload time. The lock
is for what the resolving machine is, CPython 3.11 on Linux x86_64 (the hashes are of
platform wheels), and the script refuses anything else.

``check``: the running environment holds exactly the locked versions, satisfies every
requirement of the project's pyproject.toml under every extra (a requirement added
without re-locking fails here, where ``pip check`` would not look), and contains no
CUDA build of torch and no ``nvidia-*`` package.

    python3 tools/lock.py lock --uploaded-prior-to ISO-8601 [--upgrade] [--out FILE]
    .venv/bin/python tools/lock.py check [requirements/lock.txt]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import venv
from pathlib import Path

import tomllib

ROOT = Path(__file__).resolve().parents[1]
PROJECT = "lsrc_env"
# The resolver's own version is part of what makes the lock reproducible; 26.0 is the
# first pip with --uploaded-prior-to.
PIP_VERSION = "26.3.1"
PACKAGING_VERSION = "26.2"
PLATFORM = ("Linux", "x86_64", (3, 11))
# Distribution name prefixes of CUDA builds: none may be locked or installed (a CUDA
# torch costs several GB here and has no GPU to run on).
CUDA_PREFIXES = ("nvidia-", "cuda-", "triton")


def _canon(name: str) -> str:
    return name.lower().replace("_", "-").replace(".", "-")


def _check_platform() -> None:
    here = (platform.system(), platform.machine(), sys.version_info[:2])
    if here != PLATFORM:
        raise SystemExit(f"the lock is for CPython 3.11 on Linux x86_64; this is {here}")


def _project_extras() -> list[str]:
    data = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    return sorted(data["project"].get("optional-dependencies", {}))


def _resolve(cutoff: str, keep: dict[str, str], tmp: Path) -> str:
    """The lock's text for ``.[all]``, resolved in a new venv with the ``keep`` pins."""
    env_dir = tmp / "venv"
    venv.create(env_dir, with_pip=True)
    py = str(env_dir / "bin" / "python")
    pip = [py, "-m", "pip", "--quiet"]
    subprocess.run([*pip, "install", f"pip=={PIP_VERSION}", f"packaging=={PACKAGING_VERSION}"],
                   check=True)
    report = tmp / "report.json"
    extras = ",".join(_project_extras())
    constraints = tmp / "keep.txt"
    constraints.write_text("".join(f"{n}=={v}\n" for n, v in keep.items()), encoding="utf-8")
    try:
        subprocess.run([*pip, "install", "--dry-run", "--ignore-installed",
                        "--only-binary=:all:", "--uploaded-prior-to", cutoff,
                        "--constraint", str(constraints), "--report", str(report),
                        f".[{extras}]", "pip", "setuptools", "wheel"], check=True, cwd=ROOT)
    except subprocess.CalledProcessError:
        raise SystemExit("resolution failed" + (" with the versions of the current lock kept; "
                         "if pyproject.toml now excludes one, re-run with --upgrade (make "
                         "lock UPGRADE=1)" if keep else "")) from None
    # Markers are evaluated by the venv's packaging, not whatever the caller's Python has.
    out = subprocess.run([py, __file__, "_render", str(report), cutoff],
                         check=True, stdout=subprocess.PIPE, text=True)
    return out.stdout


def _render(report_path: str, cutoff: str) -> str:
    """The lock file's text from a pip installation report (runs in the resolving venv)."""
    from packaging.requirements import Requirement

    report = json.loads(Path(report_path).read_text(encoding="utf-8"))
    env = report["environment"]
    items = {_canon(i["metadata"]["name"]): i for i in report["install"]}
    # Who pulls in what, with the extras each package is asked for: the project under
    # every extra, then whatever those requirements ask for, until nothing new appears.
    project = _canon(PROJECT)
    wanted: dict[str, set[str]] = {project: {"", *_project_extras()}}
    via: dict[str, set[str]] = {}
    changed = True
    while changed:
        changed = False
        for name, extras in list(wanted.items()):
            for spec in items[name]["metadata"].get("requires_dist", []):
                req = Requirement(spec)
                dep = _canon(req.name)
                hits = [e for e in sorted(extras)
                        if req.marker is None or req.marker.evaluate({**env, "extra": e})]
                if not hits or dep == name:
                    continue
                if name != project:
                    label = name
                elif "" in hits:
                    label = PROJECT
                else:
                    label = ", ".join(f"{PROJECT}[{e}]" for e in hits)
                via.setdefault(dep, set()).add(label)
                new = set(req.extras) - wanted.get(dep, set())
                if dep not in wanted or new:
                    wanted.setdefault(dep, {""}).update(new)
                    changed = True
    via.setdefault("pip", set()).add("make install (the installer)")
    for name in ("setuptools", "wheel"):
        via.setdefault(name, set()).add("pyproject.toml [build-system]")

    lines = [
        f"# Exact pins of {PROJECT}[all] for CPython {env['python_version']} on "
        f"{env['platform_system']} {env['platform_machine']}, with the sha256 of the wheel",
        "# pip installs here. Made by `make lock` (tools/lock.py, pip "
        f"{PIP_VERSION}) from packages",
        f"# uploaded before {cutoff}, keeping the versions already locked. Do not edit:",
        "# change pyproject.toml and run `make lock`; `make lock UPGRADE=1` takes new releases.",
    ]
    problems = []
    for name in sorted(items):
        if name == project:
            continue
        item = items[name]
        meta, info = item["metadata"], item["download_info"]
        filename = info["url"].rsplit("/", 1)[-1]
        if not filename.endswith(".whl"):
            problems.append(f"{name}: {filename} is not a wheel")
        if name.startswith(CUDA_PREFIXES):
            problems.append(f"{name} {meta['version']}: a CUDA package")
        if name == "torch" and not meta["version"].endswith("+cpu"):
            problems.append(f"torch {meta['version']}: not the CPU build")
        if name not in via:
            problems.append(f"{name}: nothing in the project asks for it")
        lines.append(f"{name}=={meta['version']} \\")
        lines.append(f"    --hash=sha256:{info['archive_info']['hashes']['sha256']}")
        lines.append("    # via " + "; ".join(sorted(via.get(name, ()))))
    if problems:
        raise SystemExit("refusing to write the lock:\n  " + "\n  ".join(problems))
    return "\n".join(lines) + "\n"


def lock(args: argparse.Namespace) -> None:
    _check_platform()
    with tempfile.TemporaryDirectory(prefix="lsrc-lock-") as tmp:
        out = ROOT / args.out
        keep = {} if args.upgrade or not out.exists() else _read_lock(out)
        text = _resolve(args.uploaded_prior_to, keep, Path(tmp))
    out.parent.mkdir(parents=True, exist_ok=True)
    partial = out.with_suffix(".tmp")
    partial.write_text(text, encoding="utf-8")
    os.replace(partial, out)
    print(f"{args.out}: {text.count('--hash=')} packages")


def _read_lock(path: Path) -> dict[str, str]:
    pins = {}
    for line in path.read_text(encoding="utf-8").splitlines():
        if line and not line[0].isspace() and not line.startswith("#"):
            name, version = line.split(" ", 1)[0].split("==")
            pins[_canon(name)] = version
    return pins


def check(args: argparse.Namespace) -> None:
    from importlib import metadata

    from packaging.requirements import Requirement
    from packaging.version import Version

    pins = _read_lock(ROOT / args.lock)
    installed = {_canon(d.metadata["Name"]): d.version for d in metadata.distributions()
                 if d.metadata["Name"]}
    installed.pop(_canon(PROJECT), None)
    errors = [f"{n}: locked {v}, installed {installed.get(n, 'nothing')}"
              for n, v in pins.items() if installed.get(n) != v]
    errors += [f"{n} {v}: a CUDA package" for n, v in installed.items()
               if n.startswith(CUDA_PREFIXES)]
    if "torch" in installed and Version(installed["torch"]).local != "cpu":
        errors.append(f"torch {installed['torch']}: not the CPU build")
    extras = ["", *_project_extras()]
    data = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]
    specs = list(data["dependencies"]) + [
        s for group in data.get("optional-dependencies", {}).values() for s in group]
    for spec in specs:
        req = Requirement(spec)
        name = _canon(req.name)
        if name == _canon(PROJECT) or (req.marker and not any(
                req.marker.evaluate({"extra": e}) for e in extras)):
            continue
        have = installed.get(name)
        if have is None or not req.specifier.contains(have, prereleases=True):
            errors.append(f"pyproject.toml asks for {spec!r}, the environment has "
                          f"{have or 'nothing'} (re-run `make lock`?)")
    unlocked = sorted(set(installed) - set(pins))
    if unlocked:
        print("not in the lock (installed by hand?): " + ", ".join(unlocked))
    if errors:
        raise SystemExit(f"environment does not match {args.lock}:\n  " + "\n  ".join(errors))
    print(f"environment matches {args.lock}: {len(pins)} packages, torch "
          f"{installed.get('torch', 'absent')}, no CUDA packages")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True)
    p_lock = sub.add_parser("lock", help="resolve .[all] into the lock file")
    p_lock.add_argument("--uploaded-prior-to", required=True,
                        help="ISO-8601 time: later uploads are not considered")
    p_lock.add_argument("--upgrade", action="store_true",
                        help="do not keep the versions of the current lock")
    p_lock.add_argument("--out", default="requirements/lock.txt")
    p_check = sub.add_parser("check", help="check this environment against the lock")
    p_check.add_argument("lock", nargs="?", default="requirements/lock.txt")
    p_render = sub.add_parser("_render")
    p_render.add_argument("report")
    p_render.add_argument("cutoff")
    args = p.parse_args()
    if args.command == "_render":
        sys.stdout.write(_render(args.report, args.cutoff))
    else:
        {"lock": lock, "check": check}[args.command](args)


if __name__ == "__main__":
    main()
