"""Gymnasium's deterministic toy-text environments as tics task files (SPEC §10).

    python -m tics.gymnasium Taxi-v4 --out taxi.toml
    python -m tics.gymnasium FrozenLake-v1 --option map_name='"8x8"' --option is_slippery=False \\
        --out lake8.toml

It reads ``env.unwrapped.P`` — for each state and action the list of ``(probability, next
state, reward, terminated)`` — and writes one row per state of ``next``, ``reward`` and
``outcome``:

* a transition that does not terminate goes on (``c``);
* one that terminates with the largest reward any terminating transition has is a success
  (``s``): Taxi's drop-off at the destination, CliffWalking's goal, FrozenLake's goal;
* any other that terminates is a failure (``f``): FrozenLake's holes, and the absorbing
  terminal states' own steps (no episode acts there: it ended on the way in).

The start states are those of ``initial_state_distrib`` with a non-zero probability, which
must all have the same one (tics draws a start uniformly). A stochastic environment — any
``P[s][a]`` with two outcomes of non-zero probability, as FrozenLake's default
``is_slippery=True`` — is refused, with a message that says so. The criteria are ``optimal``
(each start's fewest steps) and ``slack2`` (two more). Gymnasium is an optional dependency:
``pip install gymnasium``.
"""

import argparse
import ast
import sys

# Actions in Gymnasium's order, by the environment's name before its version.
ACTIONS = {
    "Taxi": ["South", "North", "East", "West", "Pickup", "Dropoff"],
    "FrozenLake": ["Left", "Down", "Right", "Up"],
    "CliffWalking": ["Up", "Right", "Down", "Left"],
}

TAXI_PLACES = ["R", "G", "Y", "B"]


class NotDeterministic(ValueError):
    """An environment with a state and action of several possible outcomes."""


def _quoted(text):
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def _state_names(env, n_states):
    """Names for messages: the grid cell, or Taxi's decoded state."""
    inner = env.unwrapped
    if hasattr(inner, "decode") and n_states == 500:
        names = []
        for s in range(n_states):
            row, col, passenger, destination = inner.decode(s)
            where = "in the taxi" if passenger == 4 else f"at {TAXI_PLACES[passenger]}"
            names.append(f"taxi r{row}c{col}, passenger {where}, to {TAXI_PLACES[destination]}")
        return names
    shape = getattr(inner, "shape", None)
    if shape is None and hasattr(inner, "desc"):
        shape = inner.desc.shape
    if shape is not None and shape[0] * shape[1] == n_states:
        return [f"r{s // shape[1]}c{s % shape[1]}" for s in range(n_states)]
    return None


def transitions(env):
    """``P`` as one ``(next, reward, terminated)`` per state and action, refusing one with
    several outcomes."""
    P = env.unwrapped.P
    n_states = len(P)
    n_actions = len(P[0])
    table = []
    for s in range(n_states):
        row = []
        for a in range(n_actions):
            outcomes = [t for t in P[s][a] if t[0] > 0]
            if len(outcomes) != 1:
                raise NotDeterministic(
                    f"state {s}, action {a} has {len(outcomes)} outcomes of non-zero "
                    "probability: the environment is stochastic, and a task file is "
                    "deterministic (for FrozenLake, pass --option is_slippery=False)")
            _, to, reward, terminated = outcomes[0]
            row.append((int(to), float(reward), bool(terminated)))
        table.append(row)
    return table


def task_text(env, name):
    """The task file of ``env``, a Gymnasium environment with a deterministic ``P``."""
    table = transitions(env)
    n_states, n_actions = len(table), len(table[0])
    terminal_rewards = [r for row in table for (_, r, done) in row if done]
    if not terminal_rewards:
        raise ValueError(f"{name}: no transition terminates, so no episode can succeed")
    best = max(terminal_rewards)
    distribution = env.unwrapped.initial_state_distrib
    starts = [s for s in range(n_states) if distribution[s] > 0]
    if len({float(distribution[s]) for s in starts}) != 1:
        raise ValueError(f"{name}: the start states are not equally likely; tics draws them "
                         "uniformly")
    family = name.split("-")[0]
    actions = ACTIONS.get(family, [f"a{a}" for a in range(n_actions)])
    if len(actions) != n_actions:
        actions = [f"a{a}" for a in range(n_actions)]
    lines = [
        f"# {name} from Gymnasium, by python -m tics.gymnasium (SPEC §10).",
        "tics-task = 1",
        f"name = {_quoted(name)}",
        "actions = [" + ", ".join(_quoted(a) for a in actions) + "]",
        f"states = {n_states}",
    ]
    names = _state_names(env, n_states)
    if names is not None:
        lines.append("state-names = [" + ", ".join(_quoted(n) for n in names) + "]")
    lines.append("starts = [" + ", ".join(map(str, starts)) + "]")
    lines.append('criteria = [{ name = "optimal", slack = 0 }, { name = "slack2", slack = 2 }]')
    lines.append("next = [")
    lines += ["  [" + ", ".join(str(t) for (t, _, _) in row) + "]," for row in table]
    lines += ["]", "reward = ["]
    lines += ["  [" + ", ".join(repr(r) for (_, r, _) in row) + "]," for row in table]
    lines += ["]", "outcome = ["]

    def letter(reward, done):
        if not done:
            return "c"
        return "s" if reward == best else "f"

    lines += ['  "' + "".join(letter(r, d) for (_, r, d) in row) + '",' for row in table]
    lines.append("]")
    return "\n".join(lines) + "\n"


def convert(env_id, **options):
    """The task file of Gymnasium's ``env_id`` made with ``options``."""
    import gymnasium

    env = gymnasium.make(env_id, **options)
    try:
        return task_text(env, env_id)
    finally:
        env.close()


def _option(text):
    name, sep, value = text.partition("=")
    if not sep or not name:
        raise argparse.ArgumentTypeError(f"{text!r} is not NAME=VALUE")
    try:
        return name, ast.literal_eval(value)
    except (ValueError, SyntaxError):
        raise argparse.ArgumentTypeError(
            f"{value!r} is not a Python literal (quote a string: map_name='\"8x8\"')")


def main(argv=None):
    parser = argparse.ArgumentParser(
        prog="python -m tics.gymnasium",
        description="Write a deterministic Gymnasium toy-text environment as a tics task file.")
    parser.add_argument("env_id", help="e.g. Taxi-v4, CliffWalking-v1, FrozenLake-v1")
    parser.add_argument("--option", action="append", type=_option, default=[],
                        metavar="NAME=VALUE", help="a keyword of gymnasium.make (repeatable)")
    parser.add_argument("--out", help="the task file to write (default: stdout)")
    args = parser.parse_args(argv)
    try:
        import gymnasium
    except ImportError:
        print("error: Gymnasium is not installed; pip install gymnasium", file=sys.stderr)
        return 2
    try:
        text = convert(args.env_id, **dict(args.option))
    except (ValueError, TypeError, gymnasium.error.Error) as e:
        # An unknown environment or keyword, or one this format cannot hold.
        print(f"error: {args.env_id}: {e}", file=sys.stderr)
        return 2
    if args.out is None:
        sys.stdout.write(text)
    else:
        with open(args.out, "w", encoding="utf-8") as f:
            f.write(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
