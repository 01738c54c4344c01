"""Learn PathFollow with the cross-entropy method: numpy only, a linear policy, 2 cores.

    python examples/gym_cem.py                  # the documented budget (docs/gym.md)
    python examples/gym_cem.py --iterations 3   # shorter

Policy: two outputs from ten features of the observation, squashed by tanh,
steering_wheel = tanh(w_s . f) and a pedal tanh(w_p . f) that is the throttle when positive
and the brake when negative. Features: lateral and heading error, yaw rate, body slip, speed
error, the four curvature previews and a constant, each divided by a typical size.

Cross-entropy method (Rubinstein 1999; as used for control by Szita and Lorincz 2006): sample
a population of weight vectors from a diagonal Gaussian, run one episode per sample and seed
(every candidate sees the same seeds in an iteration), refit the Gaussian to the best
``elite`` candidates, add a small extra noise that decays, repeat. All candidates of an
iteration, and the mean policy's evaluation episodes, are cars of one vector environment, so
each control step of the whole population is one compiled call.

The yardstick is the pure-pursuit + PI driver (``singletrack.gym.baseline``) on the same
evaluation seeds; the script prints both scores and writes the learning curve.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import gymnasium
import numpy as np

import singletrack.gym  # noqa: F401  (registers the environments)
from singletrack.gym.baseline import run_baseline

ENV_ID = "singletrack/PathFollow-v0"
ROOT = Path(__file__).resolve().parents[1]
N_FEATURES = 10
N_OUTPUTS = 2


def features(obs: np.ndarray, names: tuple[str, ...]) -> np.ndarray:
    """(N, N_FEATURES) scaled features of observations (N, n_obs)."""
    col = {n: i for i, n in enumerate(names)}
    f = np.empty((obs.shape[0], N_FEATURES))
    f[:, 0] = obs[:, col["lateral_error_m"]] / 1.0
    f[:, 1] = obs[:, col["heading_error_rad"]] / 0.1
    f[:, 2] = obs[:, col["yaw_rate_radps"]] / 0.5
    f[:, 3] = obs[:, col["beta_rad"]] / 0.05
    f[:, 4] = (obs[:, col["vx_mps"]] - obs[:, col["target_speed_mps"]]) / 2.0
    for k in range(4):
        f[:, 5 + k] = obs[:, col[f"curvature_{k}_1pm"]] / 0.02
    f[:, 9] = 1.0
    return f


def actions(weights: np.ndarray, obs: np.ndarray, names: tuple[str, ...]) -> np.ndarray:
    """Cockpit actions (N, 3) of per-car weights (N, N_OUTPUTS, N_FEATURES)."""
    z = np.tanh(np.einsum("nof,nf->no", weights, features(obs, names)))
    a = np.zeros((obs.shape[0], 3), dtype=np.float32)
    a[:, 0] = z[:, 0]
    a[:, 1] = np.maximum(z[:, 1], 0.0)
    a[:, 2] = np.maximum(-z[:, 1], 0.0)
    return a


def episode_returns(env, weights: np.ndarray, seeds: list[int]) -> tuple[np.ndarray, int]:
    """Return of one episode per car (car i: weights[i], seed seeds[i]) and the env steps taken."""
    obs, _ = env.reset(seed=seeds)
    names = env.observation_names
    n = len(seeds)
    returns = np.zeros(n)
    done = np.zeros(n, dtype=bool)
    steps = 0
    while not done.all():
        obs, reward, term, trunc, _ = env.step(actions(weights, obs, names))
        steps += int(n - done.sum())
        returns += np.where(done, 0.0, reward)
        done |= term | trunc
    return returns, steps


def train(
    iterations: int = 15,
    population: int = 32,
    elite: int = 6,
    episodes: int = 2,
    eval_seeds: int = 8,
    seed: int = 0,
    init_std: float = 0.5,
    extra_noise: float = 0.05,
    env_options: dict | None = None,
    log=print,
) -> dict:
    """Run the CEM; returns the learning curve and the scores (see module docstring)."""
    env_options = dict(env_options or {})
    rng = np.random.default_rng(seed)
    dim = N_OUTPUTS * N_FEATURES
    n_cars = population * episodes + eval_seeds
    env = gymnasium.make_vec(ENV_ID, num_envs=n_cars, vectorization_mode="vector_entry_point", **env_options)
    eval_set = [10_000 + k for k in range(eval_seeds)]
    mean = np.zeros(dim)
    std = np.full(dim, init_std)
    curve = []
    t0 = time.perf_counter()
    env_steps = 0
    for it in range(iterations):
        cand = mean + std * rng.standard_normal((population, dim))
        train_seeds = [int(s) for s in rng.integers(0, 2**31, size=episodes)]
        w = np.concatenate([np.repeat(cand, episodes, axis=0), np.tile(mean, (eval_seeds, 1))])
        seeds = [train_seeds[k % episodes] for k in range(population * episodes)] + eval_set
        ret, steps = episode_returns(env, w.reshape(n_cars, N_OUTPUTS, N_FEATURES), seeds)
        env_steps += steps
        scores = ret[: population * episodes].reshape(population, episodes).mean(axis=1)
        best = np.argsort(scores)[::-1][:elite]
        mean = cand[best].mean(axis=0)
        std = cand[best].std(axis=0) + extra_noise * (1.0 - it / max(iterations, 1))
        eval_score = float(ret[population * episodes :].mean())
        curve.append(
            {
                "iteration": it,
                "eval_return": eval_score,
                "elite_return": float(scores[best].mean()),
                "wall_s": time.perf_counter() - t0,
            }
        )
        log(
            f"iteration {it:3d}: mean policy {eval_score:8.1f}, elite {scores[best].mean():8.1f}, "
            f"{time.perf_counter() - t0:6.1f} s"
        )
    final_env = gymnasium.make_vec(ENV_ID, num_envs=eval_seeds, vectorization_mode="vector_entry_point", **env_options)
    final, _ = episode_returns(
        final_env, np.tile(mean, (eval_seeds, 1)).reshape(eval_seeds, N_OUTPUTS, N_FEATURES), eval_set
    )
    baseline = run_baseline(final_env, eval_set)
    return {
        "curve": curve,
        "final_return": float(final.mean()),
        "baseline_return": float(baseline.mean()),
        "ratio": float(final.mean() / baseline.mean()),
        "max_return": float(env.core.max_episode_steps),
        "weights": mean.tolist(),
        "wall_s": time.perf_counter() - t0,
        "env_steps": env_steps,
        "settings": {
            "iterations": iterations,
            "population": population,
            "elite": elite,
            "episodes": episodes,
            "eval_seeds": eval_seeds,
            "seed": seed,
            "env_options": env_options,
        },
    }


def plot(result: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    it = [c["iteration"] for c in result["curve"]]
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.plot(it, [c["eval_return"] for c in result["curve"]], "o-", label="CEM mean policy (8 evaluation seeds)")
    ax.plot(it, [c["elite_return"] for c in result["curve"]], ".--", alpha=0.6, label="CEM elite (training seeds)")
    ax.axhline(result["baseline_return"], color="k", label="pure pursuit + PI baseline")
    ax.axhline(0.9 * result["baseline_return"], color="k", ls=":", label="90 % of the baseline")
    ax.set_xlabel("CEM iteration")
    ax.set_ylabel(f"episode return (max {result['max_return']:g})")
    ax.set_title(f"PathFollow-v0, linear policy: {result['wall_s']:.0f} s on this machine")
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--iterations", type=int, default=15)
    ap.add_argument("--population", type=int, default=32)
    ap.add_argument("--elite", type=int, default=6)
    ap.add_argument("--episodes", type=int, default=2, help="training episodes per candidate")
    ap.add_argument("--eval-seeds", type=int, default=8)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--max-episode-steps", type=int, default=None, help="shorter episodes (default: the env's)")
    ap.add_argument("--figure", type=Path, default=ROOT / "docs" / "img" / "gym_learning_curve.png")
    ap.add_argument("--json", type=Path, default=None, help="write the result here")
    args = ap.parse_args(argv)
    env_options = {} if args.max_episode_steps is None else {"max_episode_steps": args.max_episode_steps}
    result = train(
        args.iterations, args.population, args.elite, args.episodes, args.eval_seeds, args.seed, env_options=env_options
    )
    plot(result, args.figure)
    print(
        f"CEM {result['final_return']:.1f}, baseline {result['baseline_return']:.1f} "
        f"({100 * result['ratio']:.1f} % of the baseline) in {result['wall_s']:.0f} s, "
        f"{result['env_steps']} env steps; figure {args.figure}"
    )
    if args.json:
        args.json.write_text(json.dumps(result, indent=1))
    return result


if __name__ == "__main__":
    sys.exit(0 if main() else 1)
