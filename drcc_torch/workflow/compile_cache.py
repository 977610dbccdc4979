"""Where ``sim.compile=auto`` learns whether torch's on-disk caches hold a config's compiled chunk.

A compiled run creates a marker file named by a hash of its resolved config less the keys that do not reach
the compiled graph as constants (:data:`NOT_IN_GRAPH`: values that enter as tensors, such as seeds and initial
states, and settings of the run around the loop), beside torch's caches (``TORCHINDUCTOR_CACHE_DIR``,
default ``/tmp/torchinductor_$USER``). The marker only predicts; what is compiled and loaded is decided by
torch's own cache keys, so a stale marker costs one slower run, never a wrong number.
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Iterable

import torch
from omegaconf import DictConfig, OmegaConf

import drcc_torch

__all__ = ["NOT_IN_GRAPH", "marker_path", "graph_key", "config_without"]

#: config keys whose values do not change the compiled chunk's graph
NOT_IN_GRAPH = ("seed", "init.state", "init.weights", "critic.seed", "critic.init_weights", "sim.t_final", "sim.compile",
                "sim.log_every", "resume", "progress", "logger", "torch_threads", "overwrite", "trust", "checkpoint", "hydra")


def config_without(cfg: DictConfig, keys: Iterable[str]) -> dict:
    """``cfg`` resolved to plain containers, less the dotted ``keys`` (``init.state``) it has."""
    tree = OmegaConf.to_container(cfg, resolve=True)
    for key in keys:
        *parents, leaf = key.split(".")
        node = tree
        for part in parents:
            node = node.get(part) if isinstance(node, dict) else None
        if isinstance(node, dict):
            node.pop(leaf, None)
    return tree


def graph_key(cfg: DictConfig) -> str:
    """A hash of what in ``cfg`` shapes the compiled chunk, with torch's and this package's versions."""
    tree = config_without(cfg, NOT_IN_GRAPH)
    text = json.dumps([torch.__version__, drcc_torch.__version__, tree], sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:32]


def marker_path(cfg: DictConfig) -> str:
    """The marker file of ``cfg``'s compiled chunk."""
    from torch._inductor.runtime.cache_dir_utils import cache_dir

    return os.path.join(cache_dir(), "drcc_torch", graph_key(cfg))
