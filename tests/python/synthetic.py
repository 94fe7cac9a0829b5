"""A small hand-checkable dataset in the exact layout and Arrow types `tics sweep` writes.

`SESSIONS_SCHEMA` and `CURVES_SCHEMA` are the contract's schemas (without the `experiment`
partition column, which lives in the path); the tests also check the real binary's output
against them. `write_dataset(DIR)` writes `CONFIGS` as
`DIR/{sessions,curves}/experiment=NAME/config-XXXX.parquet`, zstd-compressed, with the
provenance key-value metadata.
"""

import json
import math

import pyarrow as pa
import pyarrow.parquet as pq

CONFIG_FIELDS = [
    ("config_index", pa.uint32()),
    ("domain", pa.dictionary(pa.int32(), pa.string())),
    ("map", pa.string()),
    ("model", pa.string()),
    ("decision", pa.string()),
    ("protocol", pa.string()),
    ("signal_choice", pa.string()),
    ("teacher_policy", pa.string()),
    ("contingency", pa.string()),
    ("feedback_update", pa.string()),
    ("representation", pa.string()),
    ("learner", pa.string()),
    ("ties", pa.string()),
    *[(name, pa.float64()) for name in [
        "instruction_rate", "instruction_error", "feedback_rate", "feedback_error",
        "gamma", "alpha", "beta", "epsilon", "epsilon_decay", "ask_below", "q_rate",
        "shaping_rate",
    ]],
    ("sessions", pa.uint32()),
    ("episodes", pa.uint32()),
    ("max_steps", pa.uint32()),
    ("signals_per_action", pa.uint32()),
    ("seed", pa.uint64()),
]
SESSIONS_SCHEMA = pa.schema(CONFIG_FIELDS + [
    ("session", pa.uint32()),
    ("criterion", pa.string()),
    ("converged", pa.bool_()),
    ("stable_episodes", pa.uint32()),
    ("horizon", pa.uint32()),
    ("convergence", pa.string()),
    ("behaviour", pa.string()),
    ("convergence_episode", pa.uint32()),
    ("steps_to_convergence", pa.uint64()),
    ("feedback_to_convergence", pa.uint64()),
    ("instructions_total", pa.uint64()),
    ("feedback_total", pa.uint64()),
    ("steps_total", pa.uint64()),
    ("episodes_cut", pa.uint32()),
    ("diverged", pa.bool_()),
    ("negative_feedback_total", pa.uint64()),
    ("states_visited", pa.uint32()),
    ("undesired_states_visited", pa.uint32()),
    ("undesired_steps", pa.uint64()),
    ("values_learned", pa.uint32()),
])
CURVES_SCHEMA = pa.schema(CONFIG_FIELDS + [
    ("stable_episodes", pa.uint32()),
    ("horizon", pa.uint32()),
    ("convergence", pa.string()),
    ("behaviour", pa.string()),
    # The contract lists `sessions` again after `episode`; a file cannot hold two columns of
    # one name, so it is the configuration's `sessions` above.
    ("episode", pa.uint32()),
    *[(name, pa.float64()) for name in [
        "steps_median", "steps_min", "steps_max", "steps_p10", "steps_p90", "steps_mean",
        "feedback_mean", "instructions_mean",
    ]],
])

DEFAULTS = dict(
    map=None, decision="arbitrate", instruction_rate=1.0, instruction_error=0.0,
    feedback_rate=1.0, feedback_error=0.0, gamma=0.9, alpha=0.3, beta=1.0, epsilon=0.1,
    epsilon_decay=1.0, episodes=40, max_steps=100, seed=7, stable_episodes=5,
    horizon=None, convergence="window", protocol="transparent", signal_choice="uniform",
    teacher_policy="preferred", ask_below=0.5, signals_per_action=1, representation="small",
    learner="tics", q_rate=0.3, shaping_rate=0.3, ties="random", behaviour="on",
    contingency="counts", feedback_update="direct",
)

# Steps to convergence per session and criterion; None = did not converge. The lists are
# deliberately unsorted and experiments/criteria are written out of report order.
CONFIGS = [
    dict(experiment="sparse", config_index=0, domain="sorting", model="FB+PU",
         instruction_rate=1.0, results={"sort5": [3, 1, 2], "sort4": [6, 4, 5]}),
    dict(experiment="sparse", config_index=1, domain="sorting", model="FB+PU",
         instruction_rate=0.5, results={"sort5": [8, None, 9], "sort4": [12, None, 10]}),
    dict(experiment="sparse", config_index=2, domain="sorting", model="FB+PU",
         instruction_rate=0.0, results={"sort5": [None] * 3, "sort4": [None] * 3}),
    dict(experiment="ideal", config_index=1, domain="maze", map="standard", model="RL",
         decision="im-only", results={"horizon": [None] * 5}),
    dict(experiment="ideal", config_index=0, domain="sorting", model="FB+PU",
         results={"sort5": [5, None, 7, None, 9], "sort4": [10, 2, 3, 4, 1]}),
    dict(experiment="long", config_index=0, domain="maze-simplified", model="FB",
         episodes=30, results={"horizon": [20000, 60000]}),
    dict(experiment="long", config_index=1, domain="maze-simplified", model="FB",
         episodes=40, results={"horizon": [100, 200]}),
]


def feedback_of(steps):
    return steps // 2


def instructions_of(steps):
    return steps // 3 + 1


# What each conditional parameter needs in the model to matter; without it the dataset writes
# null, as `tics sweep` does (SPEC §6).
INERT_UNLESS = {
    "decision": ("PU", "RU"), "instruction_rate": ("PU", "RU"), "instruction_error": ("PU", "RU"),
    "feedback_rate": ("FB",), "feedback_error": ("FB",), "gamma": ("RL", "RU"),
    "alpha": ("RL", "RU"), "protocol": ("PU", "RU"), "signals_per_action": ("PU", "RU"),
    "teacher_policy": ("FB", "PU", "RU"), "contingency": ("PU", "RU"),
    "feedback_update": ("FB",),
}


def config_columns(spec):
    config = {**DEFAULTS, **{k: v for k, v in spec.items() if k not in ("experiment", "results")}}
    config["sessions"] = len(next(iter(spec["results"].values())))
    parts = config["model"].split("+")
    for name, needs in INERT_UNLESS.items():
        if not any(p in parts for p in needs):
            config[name] = None
    # The variants' parameters that the configuration itself rules out.
    if config["protocol"] != "ask":
        config["ask_below"] = None
    if not config["signals_per_action"] or config["signals_per_action"] == 1:
        config["signal_choice"] = None
    # The robot experiment's: its domain's, and learner q-robot's (SPEC §8).
    if config["domain"] != "robot-sorting":
        config["representation"] = None
    if config["learner"] != "q-robot":
        config["q_rate"] = config["shaping_rate"] = config["ties"] = None
    return config


def sessions_rows(spec):
    config = config_columns(spec)
    rows = []
    for criterion, results in spec["results"].items():
        for session, steps in enumerate(results):
            converged = steps is not None
            rows.append({
                **config,
                "session": session,
                "criterion": criterion,
                "converged": converged,
                "convergence_episode": 3 if converged else None,
                "steps_to_convergence": steps,
                "feedback_to_convergence": feedback_of(steps) if converged else None,
                # Instructions count over the whole session, converged or not.
                "instructions_total": instructions_of(steps if converged else 99),
                "feedback_total": 1000,
                "steps_total": 5000,
                "episodes_cut": 0 if converged else 2,
                "diverged": False,
                # Counted only under behaviour = on.
                "negative_feedback_total": 300 if config["behaviour"] == "on" else None,
                "states_visited": 40 if config["behaviour"] == "on" else None,
                # Sorting and the maze name no undesired state.
                "undesired_states_visited": None,
                "undesired_steps": None,
                "values_learned": 90 if config["behaviour"] == "on" else None,
            })
    return rows


def curves_rows(spec):
    config = config_columns(spec)
    rows = []
    for episode in range(config["episodes"]):
        median = config["max_steps"] * math.exp(-episode / 8) + 4
        rows.append({
            **config, "episode": episode,
            "steps_median": median, "steps_min": 4.0, "steps_max": 2 * median,
            "steps_p10": 0.8 * median, "steps_p90": 1.5 * median, "steps_mean": 1.1 * median,
            "feedback_mean": median / 2, "instructions_mean": median / 3,
        })
    return rows


def metadata(spec):
    return {
        "tics.version": "0.1.0",
        "tics.sweep": 'name = "synthetic"\nseed = 7\n',
        "tics.sweep_name": "synthetic",
        "tics.seed": "7",
        "tics.config": json.dumps(config_columns(spec)),
        "tics.wall_seconds": "0.01",
    }


def write_dataset(directory):
    """Write `CONFIGS` under `directory` and return it."""
    for spec in CONFIGS:
        for table, rows, schema in [
            ("sessions", sessions_rows(spec), SESSIONS_SCHEMA),
            ("curves", curves_rows(spec), CURVES_SCHEMA),
        ]:
            folder = directory / table / f"experiment={spec['experiment']}"
            folder.mkdir(parents=True, exist_ok=True)
            data = pa.Table.from_pylist(rows, schema=schema.with_metadata(metadata(spec)))
            pq.write_table(data, folder / f"config-{spec['config_index']:04}.parquet",
                           compression="zstd")
    return directory
