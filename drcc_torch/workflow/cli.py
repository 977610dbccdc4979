"""The command-line entry points, on the configs shipped with the package (``drcc_torch.conf``).

    drcc-train ...        = python -m drcc_torch ... = python scripts/train.py ...      (train_main)
    drcc-evaluate ...     = python scripts/evaluate.py ...                             (evaluate_main)
    drcc-summarize DIR    = python scripts/summarize.py DIR                            (summarize_main)

(drcc-evaluate and drcc-summarize reach these through :mod:`drcc_torch.commands`, which reads the command
line, and answers ``--help``, before this module and torch are imported.)

Each puts the working directory on the import path first, so that user classes named by ``_target_``
may live beside where the run starts.
"""

from __future__ import annotations

import os
import importlib
import shutil
import sys
import tempfile
from pathlib import Path
from typing import NoReturn

import hydra
import numpy as np
from hydra.core.hydra_config import HydraConfig
from hydra.core.plugins import Plugins
from hydra.types import RunMode
from omegaconf import DictConfig, OmegaConf

from drcc_torch.errors import ConfigError
from drcc_torch.workflow.api import compose_config, config_dir, run_overrides
from drcc_torch.workflow.config import apply_runtime, build_experiment
from drcc_torch.workflow.groups import format_groups, group_rows, write_groups_csv
from drcc_torch.workflow.hydra_errors import config_error
from drcc_torch.workflow.io import check_fits, read_checkpoint, write_json, write_status
from drcc_torch.workflow.summary import (
    collect,
    format_table,
    keys_without_effect,
    no_effect_warning,
    problems,
    write_csv,
)
from drcc_torch.workflow.console import multirun_job
from drcc_torch.workflow.lifecycle import LOCK, Interrupted, folder_refusal
from drcc_torch.workflow.settings import plot_width
from drcc_torch.workflow.sweep_names import register_resolvers
from drcc_torch.workflow.train import fail, frozen_rollout, optimized_value, run_training
from drcc_torch.workflow.trust import check_targets, command_trust, config_diff
from drcc_torch.workflow.usage import evaluate_parser, summarize_parser

__all__ = [
    "train_main",
    "evaluate_main",
    "summarize_main",
    "statistics",
    "with_resumed_overrides",
    "invoked_as",
]


#: the Hydra plugins behind ``hydra/launcher=batched`` and ``hydra/sweeper=batched``: (module, class)
PLUGINS = (
    ("hydra_plugins.drcc_torch_launcher.batched_launcher", "BatchedLauncher"),
    ("hydra_plugins.drcc_torch_launcher.batched_sweeper", "BatchedSweeper"),
)


def _cwd_on_path() -> None:
    sys.path.insert(0, os.getcwd())


# ---------------------------------------------------------------------------------------------- train


def with_resumed_overrides(argv: list[str]) -> list[str]:
    """``resume=DIR``: the continued run is composed from DIR's own overrides, then this command's. A
    folder's overrides may not reach Hydra itself (callbacks and launchers run code at Hydra's start, before
    any check): flags, ``hydra.*`` keys and packages are refused (:func:`~drcc_torch.workflow.trust.folder_overrides`),
    and so is any override that changes the ``hydra`` node Hydra composes (a config file it selects may set one)."""
    resume = [a for a in argv if a.startswith("resume=")]
    if not resume or resume[-1] in ("resume=null", "resume=", "resume=auto"):
        return argv
    run_dir = _unquoted(resume[-1].split("=", 1)[1])
    if not os.path.lexists(run_dir):
        print(f"error: invalid config: resume={run_dir}: does not exist", file=sys.stderr)
        sys.exit(2)
    if not (Path(run_dir) / ".hydra" / "overrides.yaml").is_file():
        print(
            f"error: invalid config: resume: {run_dir} is not a run folder of scripts/train.py",
            file=sys.stderr,
        )
        sys.exit(2)
    try:
        previous, _ = run_overrides(run_dir)
    except ConfigError as exc:
        print(f"error: invalid config: {exc}", file=sys.stderr)
        sys.exit(2)
    except Exception as exc:  # a damaged overrides.yaml
        print(
            f"error: {run_dir}/.hydra/overrides.yaml: unreadable ({type(exc).__name__})",
            file=sys.stderr,
        )
        sys.exit(2)
    # a folder's name may hold what Hydra's override parser reads as syntax (``=``, a sweep's ``,``; a job folder
    # is ``3_init.weights=100_seed=0``): quoted, Hydra reads it as a path
    rest = [f"resume={_quoted(run_dir)}" if a.startswith("resume=") else a for a in argv[1:]]
    changed = _hydra_changes(previous, rest)
    if changed:
        print(
            f"error: invalid config: resume: {run_dir}/.hydra/overrides.yaml changes hydra.{changed[0]}, which a run "
            "folder may not; refused",
            file=sys.stderr,
        )
        sys.exit(2)
    return argv[:1] + previous + rest


#: the parts of the composed ``hydra`` node that follow from any override (the overrides themselves, the choices)
_HYDRA_DERIVED = ("overrides", "runtime", "job.override_dirname")
#: Hydra's flags that take a value (``--config-dir DIR`` or ``--config-dir=DIR``)
_VALUED_FLAGS = (
    "--config-dir",
    "-cd",
    "--config-path",
    "-cp",
    "--config-name",
    "-cn",
    "--experimental-rerun",
)


def _hydra_changes(folder: list[str], command: list[str]) -> list[str]:
    """The keys of the ``hydra`` node that ``folder``'s overrides change, composed with the command's own
    overrides and config folders as Hydra will (less what follows from any override, :data:`_HYDRA_DERIVED`)."""
    from hydra import compose as hydra_compose, initialize_config_dir

    _, dirs, own = _parsed(command)
    if (
        "-m" in command or "--multirun" in command
    ):  # a sweep's first job stands for all (the hydra node is theirs)
        own = _first_job(own) or own
    extra = (
        ["hydra.searchpath=[" + ",".join(f"file://{Path(d).resolve()}" for d in dirs) + "]"]
        if dirs
        else []
    )
    try:
        with initialize_config_dir(config_dir=str(config_dir()), version_base="1.3"):
            nodes = [
                hydra_compose("config", overrides=extra + ov, return_hydra_config=True).hydra
                for ov in (own, folder + own)
            ]
    except (
        Exception
    ) as exc:  # Hydra's composition errors: the run itself would stop at the same one
        _invalid(exc)
    base, theirs = (OmegaConf.to_container(n, resolve=False) for n in nodes)
    return config_diff(base, theirs, ignore=_HYDRA_DERIVED)


def _parsed(args: list[str]) -> tuple[list[str], list[str], list[str]]:
    """A command line's Hydra flags (by name: ``--config-dir``, ``-m`` ...), its config folders (``--config-dir
    DIR`` or ``--config-dir=DIR``) and its overrides."""
    flags, dirs, overrides, rest = [], [], [], iter(args)
    for a in rest:
        flag = a.split("=", 1)[0]
        if flag in _VALUED_FLAGS:
            flags.append(flag)
            value = a.split("=", 1)[1] if "=" in a else next(rest, "")
            if flag in ("--config-dir", "-cd"):
                dirs.append(value)
        elif a.startswith("-"):
            flags.append(a)
        else:
            overrides.append(a)
    return flags, dirs, overrides


def _unquoted(value: str) -> str:
    """A value as given, less one pair of surrounding quotes."""
    return value[1:-1] if len(value) >= 2 and value[0] == value[-1] and value[0] in "'\"" else value


def _quoted(value: str) -> str:
    """``value`` as a quoted Hydra override value (any characters but its quote, which is escaped)."""
    quote = "'" if "'" not in value else '"'
    return quote + value.replace(quote, "\\" + quote) + quote


def _first_job(args: list[str]) -> list[str] | None:
    """A multirun's first job's overrides (each sweep at its first value); ``None`` where a sweep cannot
    be listed without Hydra's loader (``glob(...)``)."""
    from hydra.core.override_parser.overrides_parser import OverridesParser

    try:
        parsed = OverridesParser.create().parse_overrides(args)
        return [
            f"{o.get_key_element()}={next(iter(o.sweep_string_iterator()))}"
            if o.is_sweep_override()
            else o.input_line
            for o in parsed
        ]
    except Exception:  # let Hydra report what it reports
        return None


def _invalid(exc: Exception) -> NoReturn:
    """A composition or override-parsing error of Hydra's as one line
    (:func:`~drcc_torch.workflow.hydra_errors.config_error`), and status 2."""
    fail(exc if isinstance(exc, ConfigError) else config_error(exc))


def _check_composes(args: list[str]) -> DictConfig | None:
    """A run's config, a multirun's first job's, must compose (a typo such as ``sim.tfinal=2`` or
    ``critic=mpl``): one line and status 2, as for any other config error, instead of Hydra's traceback and
    exit 1. Composed once more than Hydra composes it, through Hydra's public API
    (docs/decisions/2026-12-22-checked-mode.md), with the command's ``--config-dir`` folders. Hydra's other
    flags (``--help``, ``--cfg`` ...) are left to Hydra (``None``); else the composed config, Hydra's node
    included."""
    flags, dirs, overrides = _parsed(args)
    if any(f not in ("-m", "--multirun", "--config-dir", "-cd") for f in flags):
        return None
    dirs = dirs[-1:]  # Hydra's: the last --config-dir
    if dirs and any(o.split("=", 1)[0].lstrip("+~") == "hydra.searchpath" for o in overrides):
        return None  # both add to the search path: left to Hydra
    if dirs and not Path(dirs[0]).is_dir():
        fail(ConfigError("--config-dir", f"{dirs[0]}: no such folder"))
    if "-m" in flags or "--multirun" in flags:
        overrides = _first_job(overrides)
        if overrides is None:
            return None
    try:
        return compose_config(overrides, dirs, return_hydra_config=True)
    except Exception as exc:  # Hydra's composition and override-parsing errors, translated or not
        _invalid(exc)


def _train(cfg: DictConfig) -> float | None:
    """Hydra's task function: one run into Hydra's output folder (module level, so launchers can pickle it);
    returns the final scalar ``optimized_metric`` names (:func:`~drcc_torch.workflow.train.optimized_value`),
    which an optimising sweeper (``hydra/sweeper=optuna``) minimises or maximises.

    A config error ends a single run with one line and status 2; in a multirun it fails that job alone
    (its folder's status.json says why; it returns nothing) and the sweep goes on
    (:class:`~drcc_torch.workflow.sweep.SweepReport` lists the failed jobs and exits 1 at the end)."""
    hc = HydraConfig.get()
    out_dir = Path(hc.runtime.output_dir)
    try:
        with (
            multirun_job()
        ):  # a multirun's job reports to its train.log (drcc_torch.workflow.console)
            done = run_training(cfg, out_dir, list(hc.overrides.task), background_figures=True)
            return optimized_value(cfg, done["rollout"])
    except ConfigError as exc:
        if hc.mode != RunMode.MULTIRUN:
            if exc.key != "hydra.run.dir":  # not another run's folder: leave no empty one behind
                _remove_hydra_files(out_dir)
            fail(exc)
        if exc.key != "hydra.run.dir":  # not another run's folder: say why in this job's
            write_status(out_dir, "failed", reason=str(exc))
        print(f"error: job {hc.job.num} ({' '.join(hc.overrides.task)}): {exc}", file=sys.stderr)
    except Interrupted as exc:
        sys.exit(exc.exit_code)


def _remove_hydra_files(out_dir: Path) -> None:
    """A rejected single run's folder, if it holds only what Hydra put there (``.hydra/``, ``train.log``), and
    the folders above it that this command made (``outputs/DATE`` and ``outputs/`` itself, where they are now
    empty): only what :func:`_note_existing` saw missing before the run. A folder that existed before, the
    run's own included, is left (less Hydra's files)."""
    out_dir = Path(os.path.abspath(out_dir))
    try:
        if not out_dir.is_dir() or not {p.name for p in out_dir.iterdir()} <= {
            ".hydra",
            "train.log",
            LOCK,
        }:
            return
        shutil.rmtree(out_dir / ".hydra", ignore_errors=True)
        (out_dir / "train.log").unlink(missing_ok=True)
        (out_dir / LOCK).unlink(missing_ok=True)
        if out_dir in _EXISTING:
            return
        out_dir.rmdir()
        for folder in out_dir.parents:
            if folder in _EXISTING or not (folder in _SEEN or folder.parent in _LISTED):
                return  # there before, or not known to be new
            folder.rmdir()  # only where empty
    except OSError:
        pass


def train_main() -> None:
    """Train the DRCC critics online and write results, trajectory, checkpoint, TensorBoard logs and figures.

    Hydra's command line (overrides, ``-m`` multirun, ``--config-dir`` ...) on the package's configs
    (``DRCC_CONF`` overrides them, as for ``drcc_torch.compose``); ``resume=DIR`` continues a run.
    """
    _cwd_on_path()  # user classes named by _target_ may live beside where the run starts
    # hydra/launcher=batched also where Hydra's scan of the hydra_plugins namespace cannot list the plugin (an
    # editable install's import hook); importing its module stores the config, a regular install is scanned too.
    # By name: the plugin builds on the package, the package does not import it
    for module, name in PLUGINS:
        Plugins.instance().register(getattr(importlib.import_module(module), name))
    register_resolvers()  # hydra.sweep.subdir's ${drcc.job_dir:...} (conf/config.yaml)
    sys.argv = with_resumed_overrides(sys.argv)
    if "--help" in sys.argv[1:] or "-h" in sys.argv[1:]:  # the help names the program as invoked
        sys.argv.insert(1, f"hydra.help.app_name={_quoted(invoked_as(sys.argv[0]))}")
    try:
        conf = str(config_dir())
    except FileNotFoundError as exc:
        print(f"error: {exc}", file=sys.stderr)
        sys.exit(2)
    cfg = _check_composes(sys.argv[1:])
    _refuse_a_held_folder(sys.argv[1:])
    if "-m" not in sys.argv[1:] and "--multirun" not in sys.argv[1:]:
        _note_existing(cfg)
    hydra.main(version_base="1.3", config_path=conf, config_name="config")(_train)()


def invoked_as(argv0: str) -> str:
    """The program as its help names it, from ``sys.argv[0]``: a console script by its name (``drcc-train``),
    ``python -m drcc_torch``, a script as ``python PATH`` with PATH as given, or relative to the working
    folder where it lies below it, else by its name alone (a long absolute path would not fit the help's
    80 columns)."""
    path = Path(argv0)
    if path.name == "__main__.py":
        return "python -m drcc_torch"
    if path.suffix != ".py":
        return path.name
    if path.is_absolute():
        try:
            path = path.relative_to(Path.cwd())
        except ValueError:
            path = Path(path.name)
    return f"python {path}"


#: where this process's run folder goes, before the run: the folders seen (the fixed part of its path,
#: ``outputs/`` of ``outputs/${now:...}``, and those above it), those whose entries were listed, and those that
#: existed. A rejected run's clean-up removes only folders seen or listed that did not exist.
_SEEN: set[Path] = set()
_LISTED: set[Path] = set()
_EXISTING: set[Path] = set()


def _note_existing(cfg: DictConfig | None) -> None:
    """Notes which folders exist where the run folder of ``cfg`` (composed with Hydra's node) goes: the part of
    ``hydra.run.dir`` before its first interpolation, the folders above it and, where it ends in an
    interpolation, the folders in it (``outputs/DATE``). Nothing where ``cfg`` is ``None``."""
    template = OmegaConf.select(cfg, "hydra.run", default=None) if cfg is not None else None
    if not isinstance(template, DictConfig):
        return
    template = OmegaConf.to_container(template, resolve=False).get("dir")
    if not isinstance(template, str) or not template:
        return
    fixed, interpolated = template.split("${", 1)[0], "${" in template
    base = Path(
        os.path.abspath(fixed if not interpolated or fixed.endswith("/") else Path(fixed).parent)
    )
    for folder in (base, *base.parents):
        _SEEN.add(folder)
        if folder.is_dir():
            _EXISTING.add(folder)
    if interpolated:
        try:
            _EXISTING.update(base / e.name for e in os.scandir(base) if e.is_dir())
        except FileNotFoundError:  # none there: any folder in it is the run's
            pass
        except OSError:  # unreadable: its entries are not known to be new
            return
        _LISTED.add(base)


def _refuse_a_held_folder(args: list[str]) -> None:
    """A single run into a folder named on the command line (``hydra.run.dir=DIR``) that holds another run is
    refused here, before Hydra writes its ``.hydra/`` into it (which would leave that run unresumable): as
    :func:`~drcc_torch.workflow.lifecycle.claim_folder` refuses it, unless ``overwrite=true`` or ``resume=auto``
    (which continues or ends that run itself). A folder holding a link where a run writes, or one another
    process holds (:func:`~drcc_torch.workflow.lifecycle.held`), is refused whatever the options."""
    if "-m" in args or "--multirun" in args:
        return
    given = {
        a.split("=", 1)[0].lstrip("+"): a.split("=", 1)[1]
        for a in args
        if "=" in a and not a.startswith("-")
    }
    run_dir = _unquoted(given.get("hydra.run.dir", ""))
    if not run_dir or "${" in run_dir:
        return
    overwrite = given.get("overwrite", "false").lower() in ("true", "1", "yes", "on")
    refusal = folder_refusal(Path(run_dir), overwrite, given.get("resume") == "auto")
    if refusal is not None:  # before Hydra writes .hydra/ and train.log into it
        fail(refusal)


# ------------------------------------------------------------------------------------------- evaluate


def statistics(metrics: dict, diverged: np.ndarray) -> dict[str, dict[str, float]]:
    """Mean, 95th percentile and max of each metric over all (element, follower) pairs."""
    out = {}
    for key, value in metrics.items():
        v = np.asarray(value.cpu() if hasattr(value, "cpu") else value, dtype=float).ravel()
        out[key] = {
            "mean": float(v.mean()),
            "p95": float(np.percentile(v, 95)),
            "max": float(v.max()),
        }
    out["diverged"] = {"count": int(diverged.sum()), "of": int(diverged.size)}
    return out


def evaluate_main(argv: list[str] | None = None) -> None:
    """Evaluate a learned policy frozen (learning off) on a new batch; writes ``evaluation.json``.

    ``run_dir=DIR [element=K] [out=FILE] [overrides...]``: the run's own overrides are applied first, then
    these; the critic parameters are the run's final ones (of batch element K, default 0) for every new
    element. Writes to the run folder (or to ``out=FILE``).
    """
    _cwd_on_path()
    argv = evaluate_parser().parse_args(argv).overrides  # --help, and no flags
    opts = {
        a.split("=", 1)[0]: a.split("=", 1)[1]
        for a in argv
        if a.split("=", 1)[0] in ("run_dir", "element", "out")
    }
    overrides = [a for a in argv if a.split("=", 1)[0] not in opts]
    if "run_dir" not in opts:
        evaluate_parser().print_usage(sys.stderr)
        sys.exit(2)
    run_dir = Path(opts["run_dir"])
    try:
        try:
            ckpt = read_checkpoint(run_dir)
        except FileNotFoundError as exc:
            raise ConfigError("run_dir", str(exc)) from None
        previous, dirs = run_overrides(run_dir)
        cfg = compose_config(previous + ["logger=none", "progress=false"] + overrides, dirs)
        check_targets(
            cfg, command_trust(overrides), f"run folder {run_dir}"
        )  # trust: this command's, not the folder's
        try:
            element = int(opts.get("element", 0))
        except ValueError:
            raise ConfigError("element", f"must be an integer, got {opts['element']!r}") from None
        out = Path(opts.get("out", run_dir / "evaluation.json"))
        _writable(out)  # before the evaluation, not after it
        apply_runtime(cfg)
        experiment = build_experiment(cfg)
        check_fits(
            ckpt, experiment, run_dir / "checkpoint.pt"
        )  # the learned parameters of this critic
        params = ckpt["params"]
        if not 0 <= element < params.shape[0]:
            raise ConfigError("element", f"the run has {params.shape[0]} elements, got {element}")
    except ConfigError as exc:
        fail(exc)
    rollout = frozen_rollout(experiment, params[element])
    stats = statistics(rollout.metrics, rollout.diverged.cpu().numpy())
    B, N = rollout.batch_size, rollout.num_agents
    print(
        f"frozen policy of {run_dir} (element {element}) on {B} elements x {N} followers, t_final = {float(rollout.t[-1]):g} s"
    )
    print(f"{'metric':<34} {'mean':>12} {'p95':>12} {'max':>12}")
    for key, s in stats.items():
        if key != "diverged":
            print(f"{key:<34} {s['mean']:12.4e} {s['p95']:12.4e} {s['max']:12.4e}")
    print(f"diverged: {stats['diverged']['count']} of {B}")
    write_json(
        out,
        {"run_dir": str(run_dir), "element": element, "overrides": overrides, "statistics": stats},
    )
    print(f"wrote {out}")


def _writable(out: Path) -> None:
    """A :class:`ConfigError` naming ``out`` unless a file can be written there: its folder exists and takes a
    new file (tried, then removed), and ``out`` is not a link or anything but a regular file."""
    if not out.parent.is_dir():
        raise ConfigError("out", f"folder {out.parent} does not exist")
    if os.path.lexists(out) and (out.is_symlink() or not out.is_file()):
        raise ConfigError("out", f"{out} exists and is not a regular file")
    try:
        fd, name = tempfile.mkstemp(prefix=f".{out.name}.", suffix=".tmp", dir=out.parent)
    except OSError as exc:
        raise ConfigError("out", f"folder {out.parent} is not writable ({exc.strerror})") from None
    os.close(fd)
    os.unlink(name)


# ------------------------------------------------------------------------------------------ summarize


def summarize_main(argv: list[str] | None = None) -> None:
    """Summarise a Hydra multirun: one row per job (overrides, final metrics, diverged); writes summary.csv.
    Jobs that did not complete (failed, interrupted, running, damaged) are listed by folder; then exit 1."""
    parser = summarize_parser()
    args = parser.parse_args(argv)
    try:
        plot_width("--width", args.width)
    except ConfigError as exc:
        parser.error(str(exc))
    if not args.sweep_dir.is_dir():
        print(f"error: {args.sweep_dir} is not a folder", file=sys.stderr)
        sys.exit(2)
    rows = collect(args.sweep_dir)
    if not rows:
        print(f"error: no job folders below {args.sweep_dir}", file=sys.stderr)
        sys.exit(2)
    print(format_table(rows))
    path = write_csv(rows, args.sweep_dir / "summary.csv")
    print(f"\n{len(rows)} jobs; wrote {path}")
    if args.group_by:
        groups = group_rows(rows, args.group_by)
        print("\n" + format_groups(groups, args.group_by))
        print(
            f"\n{len(groups)} groups; wrote {write_groups_csv(groups, args.group_by, args.sweep_dir / 'summary_grouped.csv')}"
        )
    from drcc_torch.workflow.sweep_report import write_report  # matplotlib: only this command draws

    print(
        f"wrote {write_report(args.sweep_dir, rows, args.group_by, args.width, not args.no_titles)} "
        "(the tables, every job's tracking error, "
        "the metrics against each swept key)"
    )
    for key in keys_without_effect(args.sweep_dir, rows):
        print(no_effect_warning(key), file=sys.stderr)
    if problems(rows):  # failed, interrupted, still running or damaged jobs: listed above
        sys.exit(1)
