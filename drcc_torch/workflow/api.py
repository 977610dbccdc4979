"""The Python API (DESIGN §6): ``compose`` an experiment from the package's configs, ``train`` into a run folder,
``load_run`` a result.

    import drcc_torch
    exp = drcc_torch.compose(["experiment=vl2010", "sim.t_final=40"])
    rollout = exp.run()                       # the same run as `python scripts/train.py ...`, in memory
    run = drcc_torch.train(["experiment=vl2010"], "runs/vl")   # and with its folder: a LoadedRun
    run = drcc_torch.load_run("outputs/DATE/TIME")
    run.value(E, agent=0)                     # the learned V̂_1 at errors E (..., n)
    run.trajectory["x"]                       # the recorded states, time axis first
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from importlib import resources
from pathlib import Path

import torch
from hydra import compose as hydra_compose
from hydra import initialize_config_dir
from hydra.core.global_hydra import GlobalHydra
from hydra.errors import HydraException
from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import OmegaConfBaseException

from drcc_torch.workflow.config import apply_runtime, build_seeded
from drcc_torch.workflow.hydra_errors import config_error
from drcc_torch.sim.experiment import Experiment
from drcc_torch.workflow.io import (
    check_fits,
    read_checkpoint,
    read_results,
    read_trajectory,
    read_yaml,
    upgrade_config,
)
from drcc_torch.workflow.trust import check_targets, folder_overrides
from drcc_torch.models.layout import public_call

__all__ = [
    "compose",
    "compose_config",
    "config_dir",
    "train",
    "load_run",
    "LoadedRun",
    "run_overrides",
]


def _packaged_conf() -> Path:
    """The configs shipped as the package ``drcc_torch.conf`` (the repository's ``conf/``, mapped by
    pyproject's package-dir), else the source tree's ``conf/`` beside ``drcc_torch/``."""
    try:
        path = Path(str(resources.files("drcc_torch.conf")))
    except (
        ModuleNotFoundError,
        TypeError,
    ):  # e.g. an editable install made before conf/ was a package
        path = None
    if path is not None and (path / "config.yaml").is_file():
        return path
    return Path(__file__).resolve().parents[2] / "conf"


def config_dir() -> Path:
    """The package's ``conf/`` (override with the ``DRCC_CONF`` environment variable)."""
    env = os.environ.get("DRCC_CONF")
    path = Path(env) if env else _packaged_conf()
    if not (path / "config.yaml").is_file():
        raise FileNotFoundError(
            f"no config.yaml in {path}; set DRCC_CONF to the drcc_torch conf/ folder"
        )
    return path


def compose_config(
    overrides: list[str] | None = None,
    extra_config_dirs: list[str] | None = None,
    return_hydra_config: bool = False,
) -> DictConfig:
    """The config ``scripts/train.py`` would see with ``overrides`` (Hydra's compose API), with Hydra's own
    ``hydra`` node where ``return_hydra_config``. A typo (``critic=quadratc``, ``sim.tfinal=3``) or an override
    that does not parse is a :class:`~drcc_torch.errors.ConfigError` in the command line's words
    (:func:`~drcc_torch.workflow.hydra_errors.config_error`), not Hydra's traceback."""
    ov = list(overrides or [])
    if extra_config_dirs:
        ov.append(
            "hydra.searchpath=["
            + ",".join(f"file://{Path(d).resolve()}" for d in extra_config_dirs)
            + "]"
        )
    try:
        if GlobalHydra.instance().is_initialized():
            return hydra_compose("config", overrides=ov, return_hydra_config=return_hydra_config)
        with initialize_config_dir(config_dir=str(config_dir()), version_base="1.3"):
            return hydra_compose("config", overrides=ov, return_hydra_config=return_hydra_config)
    except (
        HydraException,
        OmegaConfBaseException,
        ValueError,
    ) as exc:  # ValueError: ``critic=null``
        raise config_error(exc) from None


def compose(
    overrides: list[str] | None = None,
    extra_config_dirs: list[str] | None = None,
    *,
    runtime: bool = False,
) -> Experiment:
    """Builds the experiment of ``overrides`` on the package's configs, as ``train.py`` builds it:
    ``Experiment.run()`` gives the command line's numbers. What is drawn while building (random initial
    states, the networks' initial weights) is drawn from ``seed``, and torch's global generator and thread
    count are left as they were; ``runtime=True`` also sets them as the command line does (``torch_threads``
    and the global seed ``seed``)."""
    cfg = compose_config(overrides, extra_config_dirs)
    if runtime:
        apply_runtime(cfg)
    return build_seeded(cfg)


def train(
    overrides: list[str] | None, out_dir: str | Path, extra_config_dirs: list[str] | None = None
) -> "LoadedRun":
    """``scripts/train.py`` with ``overrides`` into the folder ``out_dir``, in this process: the same run, files,
    figures, TensorBoard events and table, through the same lifecycle (:mod:`~drcc_torch.workflow.lifecycle`:
    periodic checkpoints, SIGINT/SIGTERM, ``resume=``), and like the command line it sets torch's thread
    count and global seed. Returns the finished folder as :func:`load_run` reads it, with the run's
    :class:`~drcc_torch.sim.rollout.Rollout` as ``.rollout`` (``None`` where ``resume=auto`` found the run
    complete)."""
    from drcc_torch.workflow.train import (
        run_training,
    )  # the run's files and figures: only where a folder is written

    overrides = list(overrides or [])
    resume = [o.split("=", 1)[1] for o in overrides if o.startswith("resume=")]
    if resume and resume[-1] not in (
        "",
        "null",
        "auto",
    ):  # as the command line: the folder's overrides, then these
        overrides = run_overrides(resume[-1])[0] + overrides
    cfg = compose_config(overrides, extra_config_dirs)
    done = run_training(cfg, Path(out_dir), overrides)
    experiment = done["experiment"] or build_seeded(cfg)  # this caller's own config: trusted
    return LoadedRun(out_dir, experiment=experiment, rollout=done["rollout"], paths=done["paths"])


def run_overrides(run_dir: str | Path) -> tuple[list[str], list[str]]:
    """The command-line overrides a run was made with and any extra config folders (``--config-dir``); refused
    (:class:`~drcc_torch.errors.ConfigError`) where they hold flags or reach Hydra's own config, and less ``trust=``
    and ``resume=`` (:func:`~drcc_torch.workflow.trust.folder_overrides`)."""
    hydra_dir = Path(run_dir) / ".hydra"
    file = hydra_dir / "overrides.yaml"
    overrides = folder_overrides(read_yaml(file), str(file)) if os.path.lexists(file) else []
    dirs: list[str] = []
    if os.path.lexists(hydra_dir / "hydra.yaml"):
        h = OmegaConf.create(read_yaml(hydra_dir / "hydra.yaml"))
        for src in OmegaConf.select(h, "hydra.runtime.config_sources", default=[]) or []:
            if src.get("provider") == "command-line" and str(src.get("path", "")).startswith(
                "file://"
            ):
                dirs.append(str(src["path"])[len("file://") :])
    return overrides, dirs


class LoadedRun:
    """A finished run: its rebuilt experiment, learned parameters and results.

    Attributes:
        experiment: built from the resolved config saved in ``checkpoint.pt`` (or the one that ran, from
            :func:`train`).
        params: final critic parameters ``(B, N, p)``.
        results: ``results.json`` as a dict.
        rollout: the run's :class:`~drcc_torch.sim.rollout.Rollout` where :func:`train` made it, else ``None``.
        paths: the files :func:`train` wrote, by name (empty for a loaded folder).
    """

    def __init__(
        self,
        run_dir: str | Path,
        trust: Sequence[str] = (),
        *,
        experiment: Experiment | None = None,
        rollout: object | None = None,
        paths: dict | None = None,
    ) -> None:
        self.run_dir = Path(run_dir)
        ckpt = read_checkpoint(self.run_dir)
        self.checkpoint = ckpt
        if experiment is None:  # built from the folder's config: only classes it may name
            config = upgrade_config(ckpt["config"])
            check_targets(config, tuple(trust), f"run folder {self.run_dir}")
            experiment = build_seeded(OmegaConf.create(config))
        self.experiment, self.rollout, self.paths = experiment, rollout, dict(paths or {})
        self._trajectory: dict | None = None
        check_fits(ckpt, self.experiment, self.run_dir / "checkpoint.pt")
        self.experiment.field.critic.load_state_dict(ckpt.get("critic_state", {}), strict=False)
        field = self.experiment.field
        self.params = ckpt["params"].to(dtype=field.dtype, device=field.device)
        self.results = (
            read_results(self.run_dir) if (self.run_dir / "results.json").is_file() else {}
        )

    @property
    def critic(self):
        return self.experiment.field.critic

    @property
    def trajectory(self) -> dict:
        """The recorded trajectory (:func:`~drcc_torch.workflow.io.read_trajectory`): ``t``, ``x``, ``x0``,
        ``error``, ``u``, ``params``, … every ``sim.log_every`` steps, time axis first; read once."""
        if self._trajectory is None:
            self._trajectory = read_trajectory(self.run_dir)
        return self._trajectory

    def figures(self, batch: int = 0, *, width: float | None = None, titles: bool = True) -> dict:
        """The run's figures for batch element ``batch`` as matplotlib figures, in the run's style, by name
        (``tracking``, ``consensus_errors``, ``critic_weights``, ``control_inputs``,
        ``tracking_error_uncertainty``: what ``figures/`` holds for element 0); ``width``: the printed width in
        inches (``None``: the default, :data:`~drcc_torch.workflow.style.WIDTH`), ``titles``: a title above each
        (as ``plots.width`` and ``plots.titles``); the caller closes them."""
        from drcc_torch.workflow.plots import run_figures  # matplotlib: where figures are drawn
        from drcc_torch.workflow.style import WIDTH, styled
        from drcc_torch.workflow.train import critic_basis, plot_units

        B = int(self.params.shape[0])
        if not -B <= batch < B:
            raise IndexError(f"batch must be in [0, {B}), got {batch}")
        width = WIDTH if width is None else float(width)
        with styled(width):
            return run_figures(
                self.trajectory,
                batch,
                critic_basis(self.experiment),
                plot_units(self.experiment),
                width=width,
                titles=titles,
            )

    def _theta(self, agent: int, batch: int, like: torch.Tensor) -> torch.Tensor:
        B, N = self.params.shape[:2]
        if not (0 <= agent < N) or not (-B <= batch < B):
            raise IndexError(
                f"agent must be in [0, {N}) and batch in [0, {B}), got agent={agent}, batch={batch}"
            )
        return self.params[batch, agent].expand(*like.shape[:-1], self.params.shape[-1])

    def critic_module(self, agent: int = 0, batch: int = 0) -> torch.nn.Module:
        """Follower ``agent``'s learned network in batch element ``batch`` as the user's own ``nn.Module`` (a
        ``critic=module`` run): call it, ``state_dict()`` it, plot it. It is ``f``, the network inside the
        structure wrapper: ``value`` is ``V̂ = wrapper(f)`` (docs/custom_critic.md)."""
        critic = self.critic
        if not hasattr(critic, "module"):
            raise TypeError(
                f"critic_module needs a module critic (critic=module, critic=icnn); this run's critic is "
                f"{type(critic).__name__}: use value/grad"
            )
        return critic.module(self._theta(agent, batch, self.params[0, 0]).clone())

    def value(self, E: torch.Tensor, agent: int = 0, batch: int = 0) -> torch.Tensor:
        """The learned ``V̂_i(E)`` (18) of follower ``agent`` (0-based) in batch element ``batch``: ``(..., n) -> (...)``."""
        E = torch.as_tensor(E, dtype=self.params.dtype, device=self.params.device)
        return self.critic.value(E, self._theta(agent, batch, E))

    def grad(self, E: torch.Tensor, agent: int = 0, batch: int = 0) -> torch.Tensor:
        """``∇V̂_i(E)`` (19): ``(..., n)``."""
        E = torch.as_tensor(E, dtype=self.params.dtype, device=self.params.device)
        return self.critic.grad(E, self._theta(agent, batch, E))

    def control(
        self, E: torch.Tensor, x: torch.Tensor, agent: int = 0, batch: int = 0
    ) -> torch.Tensor:
        """The learned policy (21) ``u_i = −(d_i + c_i)/2 · R⁻¹ G_i(x)ᵀ ∇V̂_i(E)`` (times ``cost.coupling_gain``) at errors ``E`` and states
        ``x`` of follower ``agent`` (both ``(..., n)``): ``(..., m)``."""
        f = self.experiment.field
        kw = {"dtype": self.params.dtype, "device": self.params.device}
        E, x = torch.broadcast_tensors(torch.as_tensor(E, **kw), torch.as_tensor(x, **kw))
        theta = self._theta(agent, batch, E)

        def policy(E: torch.Tensor, x: torch.Tensor, theta: torch.Tensor) -> torch.Tensor:
            return tuple(
                f.coupling_gain * c for c in f.policy(E, theta, f.system.input_matrix_sf(x))[0]
            )

        # on every agent's slot, so that per-agent constants line up, then pick ``agent``
        def every_agent(v: torch.Tensor) -> torch.Tensor:
            return v[..., None, :].expand(*v.shape[:-1], f.num_agents, v.shape[-1])

        return public_call(policy, every_agent(E), every_agent(x), every_agent(theta), out_axes=1)[
            ..., agent, :
        ]


def load_run(run_dir: str | Path, trust: Sequence[str] = ()) -> LoadedRun:
    """Loads a run folder written by ``scripts/train.py``. Its config may name the package's classes and
    those of the ``trust`` modules only (``trust=["my_systems"]`` for a run of your own system): loading a
    folder cannot run code it brings along (:mod:`drcc_torch.workflow.trust`)."""
    return LoadedRun(run_dir, trust)
