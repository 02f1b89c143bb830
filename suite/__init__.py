"""dm_control-style tasks of the emrl suite: `suite.load(domain, task)`.

Importing `suite` selects MuJoCo's headless EGL backend (`MUJOCO_GL=egl`) unless the user
has chosen one, since MuJoCo reads the variable when it is first imported.
"""

from suite import _gl

_gl.select_backend()

from dm_control.rl import control  # noqa: E402  (after MUJOCO_GL)

from suite import acrobot, controllers, pendulum  # noqa: E402,F401  (suite.controllers)

_DOMAINS = {
    "pendulum": {"swingup": pendulum.swingup},
    "acrobot": {"balance": acrobot.balance},
}
_FALL_RULES = {"pendulum": pendulum.fallen, "acrobot": acrobot.fallen}
ALL_TASKS = tuple((domain, task) for domain, tasks in _DOMAINS.items() for task in tasks)


def parse_tasks(text: str) -> list[tuple[str, str]]:
    """"domain/task,..." as (domain, task) pairs; an unknown one raises ValueError naming it."""
    tasks = []
    for item in text.split(","):
        domain, _, task = item.partition("/")
        if (domain, task) not in ALL_TASKS:
            valid = ", ".join(f"{d}/{t}" for d, t in ALL_TASKS)
            raise ValueError(f"unknown task {item!r}; valid: {valid}")
        tasks.append((domain, task))
    return tasks


def load(domain_name: str, task_name: str, task_kwargs: dict | None = None,
         environment_kwargs: dict | None = None) -> control.Environment:
    """Returns the environment of `domain_name`/`task_name`; `task_kwargs` may hold `random`."""
    if domain_name not in _DOMAINS:
        raise ValueError(f"unknown domain {domain_name!r}; valid domains: {', '.join(_DOMAINS)}")
    tasks = _DOMAINS[domain_name]
    if task_name not in tasks:
        raise ValueError(f"unknown task {task_name!r} for domain {domain_name!r}; "
                         f"valid tasks: {', '.join(tasks)}")
    task_kwargs = dict(task_kwargs or {})
    return tasks[task_name](environment_kwargs=environment_kwargs, **task_kwargs)


def fall_rule(domain_name: str):
    """The domain's `fallen(observations, limit)`: an angle beyond +-limit rad (0: never)."""
    return _FALL_RULES[domain_name]
