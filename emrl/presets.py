"""Named, complete configurations: every value of each preset of each task, in one table.

- `emrl`: this project's learner, the soft-max actor (14) with the measured critic.
- `previous`: the paper's previous method, the Q-gradient actor, with the same critic (but
  for the mirror, record 57, which needs the soft-max actor's Omega).
- `paper`: the paper's algorithm as written: one NGnet Q(x, u) on-line at every 0.01 s step
  toward (13), lambda(t) tending to 1, units produced and deleted, the soft-max actor fitted
  by the modified on-line EM (20b), (22) at the episode's samples, starts near the upright.
  The values the paper leaves open, and why each was chosen: docs/paper-values.md.

A row is one value, a column one preset; `preset(domain, task, name)` reads a column, and
`with_overrides` changes single values of it (the command lines' `--set KEY=VALUE`).
"""

from __future__ import annotations

import dataclasses
import math

from emrl.config import NETS, AgentConfig, NetConfig

COLUMNS = (("pendulum", "swingup", "emrl"), ("pendulum", "swingup", "previous"),
           ("pendulum", "swingup", "paper"), ("acrobot", "balance", "emrl"),
           ("acrobot", "balance", "previous"), ("acrobot", "balance", "paper"))
DEFAULT_PRESET = "emrl"

PI = 3.1416
INF = math.inf  # the paper clips no weight (20b)
# ------------------------------ pendulum swingup ------------  ---------- acrobot balance ----
#                         emrl        previous    paper         emrl        previous    paper
TABLE = {
    "actor": ("softmax", "gradient", "softmax", "softmax", "gradient", "softmax"),
    "critic": ("v_model", "v_model", "q", "value_gradient", "value_gradient", "q"),
    "train_init": ("mixed", "mixed", "default", "default", "default", "default"),
    "gamma": (0.99, 0.99, 0.99, 0.99, 0.99, 0.99),
    "temperature": (0.15, 0.15, 0.15, 0.5, 0.5, 0.5),
    "hold": (10, 10, 1, 10, 10, 1),
    "trace_lambda": (0.95, 0.95, 0.0, 0.95, 0.95, 0.0),
    "replay_sweeps": (3, 3, 0, 0, 0, 0),
    "value_replay": (3, 3, 0, 0, 0, 0),
    "online_critic": (False, True, True, False, False, True),
    "replay_batch": (200, 20, 1, 20, 20, 1),
    "buffer_size": (2000, 2000, 2000, 2000, 2000, 2000),
    "mirror": (True, False, False, False, False, False),
    "model_samples": (6000, 6000, 6000, 6000, 6000, 6000),
    "model_batch": (500, 20, 20, 20, 20, 20),
    "model_action_width": (2.0, 2.0, 2.0, 2.0, 2.0, 2.0),
    "actor_fit": ("quadrature", "quadrature", "importance", "quadrature", "quadrature",
                  "importance"),
    "quadrature_points": (9, 9, 9, 41, 41, 9),
    "actor_replay": (2000, 2000, 0, 2000, 2000, 0),
    "actor_states": (250, 0, 0, 0, 0, 0),
    "max_log_weight": (5.0, 5.0, INF, 5.0, 5.0, INF),
    "actor_update": ("batch", "batch", "online", "batch", "batch", "online"),
    "actor_iterations": (3, 3, 3, 3, 10, 3),
    "actor_anchor": (2.0, 2.0, 2.0, 0.0, 0.0, 2.0),
    "actor_memory": (0.8, 0.8, 0.8, 0.0, 0.0, 0.8),
    "initial_exploration": (2.5, 2.5, 2.5, 3.0, 3.0, 3.0),
    "actor_grid": (13, 13, 0, 0, 0, 0),
    "deterministic": ("critic", "mean", "mean", "mean", "mean", "mean"),
    "late_candidates": (2, 0, 0, 0, 0, 0),
    "gradient_step": (32.0, 32.0, 32.0, 4.0, 4.0, 4.0),
    "gradient_noise": (3.0, 3.0, 3.0, 4.0, 4.0, 4.0),
    "state_scale": ((PI, 8.0), (PI, 8.0), (PI, 8.0), (0.3, 0.6, 2.0, 4.0),
                    (0.3, 0.6, 2.0, 4.0), (0.3, 0.6, 2.0, 4.0)),
    "periodic_inputs": (True, True, False, False, False, False),
    "fall_angle": (0.0, 0.0, 0.0, 0.5, 0.5, 0.0),
    "restarts": (False, False, False, True, True, False),
    "late_ridge": (1e-3, 0.0, 0.0, 0.0, 0.0, 0.0),
    "late_ridge_episode": (15, 15, 15, 15, 15, 15),
    "value_gradient_near": (0.1, 0.1, 0.1, 0.2, 0.1, 0.1),
    "produce_distance": (2.0, 2.0, 2.0, 2.0, 2.0, 2.0),
    "delete_count": (0.0, 0.0, 0.5, 0.0, 0.0, 0.5),
    "max_units": (300, 300, 300, 300, 300, 300),
    "discount_a": (0.999, 0.999, 0.999, 0.999, 0.999, 0.999),
    "critic_net.init_width": (0.25, 0.25, 0.25, 0.25, 0.25, 0.25),
    "critic_net.init_variance": (1.0, 1.0, 1.0, 1.0, 1.0, 1.0),
    "critic_net.prior_samples": (1.0, 1.0, 1.0, 1.0, 1.0, 1.0),
    "critic_net.max_discount": (0.99, 0.99, 1.0, 0.99, 0.99, 1.0),
    "critic_net.ridge": (1e-2, 1e-2, 1e-2, 1e-2, 1e-2, 1e-2),
    "critic_net.min_variance": (1e-4, 1e-4, 1e-4, 1e-4, 1e-4, 1e-4),
    "model_net.init_width": (0.25, 0.25, 0.25, 0.25, 0.25, 0.25),
    "model_net.init_variance": (0.01, 0.01, 0.01, 0.01, 0.01, 0.01),
    "model_net.prior_samples": (1.0, 1.0, 1.0, 1.0, 1.0, 1.0),
    "model_net.max_discount": (0.999, 0.999, 1.0, 0.999, 0.999, 1.0),
    "model_net.ridge": (1e-3, 1e-3, 1e-3, 1e-3, 1e-3, 1e-3),
    "model_net.min_variance": (1e-6, 1e-6, 1e-6, 1e-6, 1e-6, 1e-6),
    "actor_net.init_width": (0.08, 0.08, 0.08, 0.08, 0.08, 0.08),
    "actor_net.init_variance": (1.0, 1.0, 1.0, 1.0, 1.0, 1.0),
    "actor_net.prior_samples": (2.0, 2.0, 2.0, 2.0, 2.0, 2.0),
    "actor_net.max_discount": (0.998, 0.998, 1.0, 0.998, 0.998, 1.0),
    "actor_net.ridge": (1e-2, 1e-2, 1e-2, 1e-6, 1e-6, 1e-2),
    "actor_net.min_variance": (1.0, 1e-3, 1e-3, 16.0, 1e-3, 1e-3),
}


def names(domain: str, task: str) -> list[str]:
    """The presets of a task, the default first."""
    return [name for d, t, name in COLUMNS if (d, t) == (domain, task)]


def preset(domain: str, task: str, name: str = DEFAULT_PRESET) -> AgentConfig:
    """The config of preset `name` for a task; an unknown task or name raises ValueError."""
    if (domain, task, name) not in COLUMNS:
        tasks = sorted({f"{d} {t}" for d, t, _ in COLUMNS})
        if f"{domain} {task}" not in tasks:
            raise ValueError(f"no presets for {domain} {task}; valid: {', '.join(tasks)}")
        raise ValueError(f"unknown preset {name!r} for {domain} {task}; valid: "
                         f"{', '.join(names(domain, task))}")
    column = COLUMNS.index((domain, task, name))
    values = {key: row[column] for key, row in TABLE.items() if "." not in key}
    for net in NETS:
        values[net] = NetConfig(**{key.split(".")[1]: row[column] for key, row in TABLE.items()
                                   if key.startswith(net + ".")})
    return AgentConfig(domain=domain, task=task, **values)


def _parse_value(text: str, current):
    """`text` as the type of `current` (bool, int, float, str); "a,b,..." is a tuple of floats
    (a state scale, or a net's new-unit width per input)."""
    if "," in text or isinstance(current, tuple):
        return tuple(float(v) for v in text.split(","))
    if isinstance(current, bool):
        if text.lower() in ("true", "1", "yes"):
            return True
        if text.lower() in ("false", "0", "no"):
            return False
        raise ValueError(f"expected true or false, got {text!r}")
    if isinstance(current, int):
        return int(text)
    if isinstance(current, float):
        return float(text)
    return text


def parse_overrides(items: list[str]) -> dict[str, str]:
    """`KEY=VALUE` strings (the command lines' `--set`) as a dict; a malformed one raises."""
    overrides = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise ValueError(f"--set takes KEY=VALUE, got {item!r}")
        overrides[key] = value
    return overrides


def settable_keys() -> list[str]:
    """Every KEY that `--set` takes: the fields but domain and task, the nets' as net.field."""
    keys = []
    for field in dataclasses.fields(AgentConfig):
        if field.name in NETS:
            keys += [f"{field.name}.{f.name}" for f in dataclasses.fields(NetConfig)]
        elif field.name not in ("domain", "task"):
            keys.append(field.name)
    return keys


def with_overrides(config: AgentConfig, overrides: dict[str, str]) -> AgentConfig:
    """The config with `key=value` overrides (`critic_net.ridge` reaches into a net)."""
    values, keys = config.to_dict(), settable_keys()
    for key, text in overrides.items():
        if key not in keys:
            raise ValueError(f"unknown config key {key!r} (emrl presets lists them)")
        head, _, tail = key.partition(".")
        target, name = (values[head], tail) if tail else (values, head)
        current = getattr(getattr(config, head), tail) if tail else getattr(config, head)
        try:
            target[name] = _parse_value(text, current)
        except ValueError as error:
            raise ValueError(f"bad value for {key}: {error}") from None
    return AgentConfig.from_dict(values)
