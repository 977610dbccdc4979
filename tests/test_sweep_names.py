"""A multirun's job folders: ``NUM_`` and the swept keys only, shell-safe, at most 80 characters
(drcc_torch/workflow/sweep_names.py); ``summarize`` finds the jobs in order and reads their overrides from
``.hydra/overrides.yaml``; HPARAMS shows integer settings as integers."""

from __future__ import annotations

import shlex

import pytest
from omegaconf import OmegaConf
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator
from tensorboard.plugins.hparams.plugin_data_pb2 import HParamsPluginData

from conftest import train
from drcc_torch.workflow.summary import collect
from drcc_torch.workflow.sweep_names import MAX_NAME, constant_keys, job_dir_name
from drcc_torch.workflow.train import hparams_of


def test_a_name_is_the_number_and_the_kept_overrides():
    assert job_dir_name(3, ["seed=1", "learning.alpha=0.3", "progress=false"], ["progress"]) == (
        "3_seed=1_learning.alpha=0.3"
    )
    assert (
        job_dir_name(0, ["+extra=2", "~sim.trace", "critic@c=mlp"])
        == "0_extra=2_no-sim.trace_critic-c=mlp"
    )
    assert job_dir_name(7, ["seed=1"], ["seed"]) == "7"


@pytest.mark.parametrize(
    "override, shown",
    [
        ("init.state=[-1,1]", "init.state=-1+1"),
        ("init.weights=[[1,2],[3,4]]", "init.weights=1+2+3+4"),
        ("+note='a b'", "note=a+b"),
        ("x={a:1}", "x=a-1"),
        ("x=$(ls)*?!~^#;&|<>`", "x=-ls" + "-" * 12),
        ("path=a/b", "path=a-b"),
    ],
)
def test_a_name_holds_only_what_a_shell_leaves_alone(override, shown):
    name = job_dir_name(1, [override])
    assert name == f"1_{shown}"
    assert (
        shlex.quote(name) == name
    )  # no quotes needed: bash's and zsh's globs and separators are gone


def test_past_80_characters_long_values_give_way_to_a_hash():
    weights = "[[27.32,67.09,5.73],[48.94,55.55,48.54],[16.4,64.21,47.03]]"
    name = job_dir_name(12, [f"init.weights={weights}", "learning.alpha=10", "seed=0"])
    assert name.startswith("12_init.weights=h") and name.endswith("_learning.alpha=10_seed=0")
    assert len(name) == len("12_init.weights=h12345678_learning.alpha=10_seed=0") <= MAX_NAME
    other = job_dir_name(12, [f"init.weights={weights[:-2]}9]]", "learning.alpha=10", "seed=0"])
    assert other != name  # another value, another hash
    again = job_dir_name(3, [f"init.weights={weights}", "learning.alpha=1", "seed=1"])
    assert again.split("_")[1] == name.split("_")[1]  # the same value: the same mark in every job


def test_many_keys_keep_those_that_fit_and_a_hash_of_all():
    overrides = [f"sim.key_{i}=value{i}" for i in range(12)]
    name = job_dir_name(5, overrides)
    assert len(name) <= MAX_NAME and name.startswith("5_sim.key_0=value0_sim.key_1=value1_")
    assert name.rsplit("_", 1)[1].startswith("h") and len(name.rsplit("_", 1)[1]) == 9
    changed = job_dir_name(5, [*overrides[:-1], "sim.key_11=other"])
    assert changed != name and changed.rsplit("_", 1)[0] == name.rsplit("_", 1)[0]


def test_the_constant_keys_of_a_command_line_and_a_sweepers_params():
    arguments = [
        "seed=0,1",
        "learning.alpha=range(1,3)",
        "init.state=[-1,1]",
        "critic=glob(*)",
        "batch.size=choice(4)",  # a sweep of one value holds its key constant
        "hydra/launcher=batched",
        "+note=x",
    ]
    params = {"sim.t_final": "5", "init.weights": "interval(1,10)"}
    assert constant_keys(arguments, params) == ["sim.t_final", "init.state", "batch.size", "note"]


def test_integer_settings_are_text_in_hparams_other_numbers_numbers():
    assert hparams_of(
        ["seed=0", "+batch.size=4", "learning.alpha=1", "sim.t_final=2.5", "progress=false"]
    ) == {"seed": "0", "batch.size": "4", "learning.alpha": 1, "sim.t_final": 2.5}


@pytest.fixture(scope="module")
def sweep(tmp_path_factory):
    """12 jobs over a list-valued key and seeds, with other keys held constant."""
    root = tmp_path_factory.mktemp("names")
    proc = train(
        root,
        "init.state=[-1,1],[-2,2]",
        "seed=0,1,2,3,4,5",
        "sim.t_final=0.1",
        "figures=false",
        "ablation.baselines=[]",
        "ablation.frozen=false",
        "logger=none",
        multirun=True,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    return root


def test_a_sweeps_folders_are_named_by_number_and_swept_keys(sweep):
    names = sorted(p.name for p in sweep.iterdir() if p.is_dir())
    expected = [
        f"{k}_init.state={s}_seed={seed}"
        for k, (s, seed) in enumerate((s, seed) for s in ("-1+1", "-2+2") for seed in range(6))
    ]
    assert names == sorted(expected)
    for name in names:
        assert shlex.quote(name) == name and len(name) <= MAX_NAME
    rows = collect(
        sweep
    )  # in the jobs' order (10_ after 9_), the overrides from .hydra/overrides.yaml
    assert [r["job"] for r in rows] == expected
    assert [r["status"] for r in rows] == ["complete"] * 12
    assert rows[10]["overrides"] == (  # as the basic sweeper writes them; progress, logger: hidden
        "init.state=[-2,2] seed=4 sim.t_final=0.1 figures=False ablation.baselines=[] ablation.frozen=False"
    )
    saved = OmegaConf.load(sweep / expected[10] / ".hydra" / "overrides.yaml")
    assert "init.state=[-2,2]" in saved and "seed=4" in saved and "sim.t_final=0.1" in saved


def test_hparams_show_a_seed_as_an_integer(tmp_path):
    proc = train(
        tmp_path,
        "seed=0,1",
        "learning.alpha=0.5",
        "init.state=[-1,1]",
        "sim.t_final=0.1",
        "figures=false",
        "ablation.baselines=[]",
        multirun=True,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    for seed in (0, 1):
        acc = EventAccumulator(str(tmp_path / f"{seed}_seed={seed}"))
        acc.Reload()
        data = HParamsPluginData.FromString(
            acc.PluginTagToContent("hparams")["_hparams_/session_start_info"]
        )
        hp = data.session_start_info.hparams
        assert hp["seed"].string_value == str(seed)  # "0", not 0.0000
        assert hp["learning.alpha"].number_value == 0.5 and hp["sim.t_final"].number_value == 0.1
