"""The presets are the configurations that the learner ran with before they existed.

`tests/data/default_configs.json` holds what `default_config` gave each shipped combination
(task, actor, critic) before the presets replaced it; every preset value must equal the value
it replaced, and every value that became a constant must have had that constant's value. The
`paper` preset is the `faithful` configuration it replaced with the changes PAPER_CHANGES;
a value a decision record changed since is in ADOPTED.
"""

import json
import pathlib

import pytest

from emrl import presets
from emrl.config import NETS, AgentConfig
from emrl.critics import value_gradient
from emrl.ngnet import NGnetConfig
from emrl.presets import settable_keys, with_overrides

OLD = json.loads((pathlib.Path(__file__).parent / "data" / "default_configs.json").read_text())
RENAMED = {"buffer_size": "advantage_buffer"}
SHARED = ("produce_distance", "delete_count", "max_units", "discount_a")


def _old_kind(old: dict) -> str:
    if old["value_gradient"]:
        return "value_gradient"
    if not old["advantage_critic"]:
        return "q"
    assert old["advantage_model"]  # no preset came from the V + A form (record 04)
    return "v_model"


# What the paper preset changed in the `faithful` configuration it grew from (record 41).
PAPER_CHANGES = {"actor_grid": 0, "max_log_weight": float("inf"), "delete_count": 0.5,
                 "critic_net.max_discount": 1.0, "model_net.max_discount": 1.0,
                 "actor_net.max_discount": 1.0}
# Fields added since, at the value that every earlier config had in effect.
ADDED = {"deterministic": "mean",  # the deterministic actor was the expected output
         "late_candidates": 0}  # Omega compared the same units in every episode
# Values changed by a decision record since the presets replaced default_config.
ADOPTED = {("pendulum", "swingup", "emrl"): {"deterministic": "critic",  # record 46
                                            "late_candidates": 2,  # record 55
                                            "mirror": True},  # record 57
           ("acrobot", "balance", "emrl"): {"value_gradient_near": 0.2,  # record 48
                                            "actor_iterations": 3}}  # record 58


def _old_config(column) -> dict:
    """The default_config a preset replaced, with ADDED and ADOPTED; for `paper`,
    faithful's with ADDED and PAPER_CHANGES."""
    domain, task, name = column
    if name != "paper":
        return {**ADDED, **OLD["/".join(column)], **ADOPTED.get(column, {})}
    old = {**ADDED, **json.loads(json.dumps(OLD[f"{domain}/{task}/faithful"]))}
    for key, value in PAPER_CHANGES.items():
        head, _, tail = key.partition(".")
        if tail:
            old[head][tail] = value
        else:
            old[key] = value
            for net in NETS if key in SHARED else ():  # a shared value is in every net's
                old[net][key] = value
    return old


@pytest.mark.parametrize("column", presets.COLUMNS, ids="/".join)
def test_each_preset_is_the_default_config_it_replaced(column):
    old = _old_config(column)
    new = presets.preset(*column).to_dict()
    assert new.pop("critic") == _old_kind(old)
    for name in NETS:
        for field, value in new.pop(name).items():
            assert value == old[name][field], (name, field)
        for field in SHARED:
            assert old[name][field] == new[field], (name, field)
        library = NGnetConfig()
        assert (old[name]["initial_eta"], old[name]["discount_b"], old[name]["ridge_floor"],
                old[name]["ridge_scale"]) == (library.initial_eta, library.discount_b,
                                              library.ridge_floor, "trace")
    for field, value in new.items():
        if field not in SHARED:
            assert value == old[RENAMED.get(field, field)], field
    # the settings that became constants held those constants' values
    assert old["actor_sweeps"] == 1 and old["model_depth"] == 1
    # model_samples alone sets the model's passes: model_sweeps never asked for more
    assert old["model_sweeps"] * old["advantage_buffer"] <= old["model_samples"]
    assert old["actor_states_weighted"] == (old["actor_states"] > 0)
    assert old["value_replay_lambda"] == 0 and old["value_target"] == "behaviour"
    assert old["model_iterations"] == 0 and not old["model_step"]
    assert old["actor_batch"] == 1 or old["actor_update"] == "batch"  # step-wise (22)
    assert old["value_gradient_min_states"] == value_gradient.MIN_STATES
    if old["value_gradient"]:
        assert (old["value_gradient_rounds"], old["value_gradient_growth"],
                old["value_gradient_bound"], old["value_gradient_stable"],
                old["value_gradient_angle"]) == (
            value_gradient.DHP_ROUNDS, value_gradient.GROWTH, value_gradient.BOUND, True,
            value_gradient.MODEL_ANGLE)


def test_every_preset_names_every_value_and_the_table_is_rectangular():
    assert all(len(row) == len(presets.COLUMNS) for row in presets.TABLE.values())
    assert sorted(presets.TABLE) == sorted(settable_keys())
    assert len(settable_keys()) <= 60


def test_an_unknown_preset_or_task_is_one_line_naming_the_valid_ones():
    with pytest.raises(ValueError, match="unknown preset 'nope' for pendulum swingup; valid: "
                                         "emrl, previous, paper"):
        presets.preset("pendulum", "swingup", "nope")
    with pytest.raises(ValueError, match="no presets for cartpole swingup"):
        presets.preset("cartpole", "swingup")


def test_set_overrides_one_value_and_rejects_unknown_keys():
    config = with_overrides(presets.preset("pendulum", "swingup"),
                            {"temperature": "0.3", "actor_net.ridge": "0.5"})
    assert config.temperature == 0.3 and config.actor_net.ridge == 0.5
    assert config.gamma == presets.preset("pendulum", "swingup").gamma
    for key in ("model_sweeps", "critic_net.ridge_scale", "domain"):
        with pytest.raises(ValueError, match=f"unknown config key '{key}'"):
            with_overrides(config, {key: "1"})


def test_a_comma_separated_value_is_a_tuple_and_survives_config_json():
    config = with_overrides(presets.preset("pendulum", "swingup"),
                            {"critic_net.init_width": "0.2,0.3,0.4,0.5",
                             "state_scale": "3.0,7.0"})
    assert config.critic_net.init_width == (0.2, 0.3, 0.4, 0.5)
    assert config.state_scale == (3.0, 7.0)
    assert AgentConfig.from_dict(json.loads(config.to_json())) == config
