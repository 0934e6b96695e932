"""Random-agent rollouts of sandbox.gym's environment: steps per second at 100 and 1,000 cars (issue 25).

    python benchmarks/gym_rollout.py              # 100 and 1,000 cars, 400 steps each
    python benchmarks/gym_rollout.py --steps 1000 --sizes 100

The environment is dense_road_1000 (levels of 25 cars 4 m apart, 10 m between levels, the paper's laws)
cut to the size asked; the agent is its last car and samples its action uniformly from the action space
(scaled by 0.1, so that it mostly survives: a contact ends the episode, and the rollout then resets,
which is counted in the time). Every observer of ``laneless run`` is on (the live theory included); no
recording. Targets: at least 1,000 steps/s at 100 cars and 200 at 1,000 on a 2-core machine.
"""

from __future__ import annotations

import argparse
import time

from sandbox.gym import EnvConfig, LanelessEnv


def rollout(n: int, steps: int, seed: int = 0) -> dict:
    per_level = 25 if n >= 1000 else 10
    levels = n // per_level
    overrides = (f"formation.levels={levels}", f"formation.per_level={per_level}",
                 f"road.width_m={4 * (per_level + 1)}", "time.duration_s=600")
    env = LanelessEnv(EnvConfig(scenario="dense_road_1000", overrides=overrides))
    env.action_space.seed(seed)
    env.reset(seed=seed)
    resets = 0
    t0 = time.perf_counter()
    for _ in range(steps):
        _, _, term, trunc, _ = env.step(env.action_space.sample() * 0.1)
        if term or trunc:
            resets += 1
            env.reset(seed=seed + resets)
    wall = time.perf_counter() - t0
    env.close()
    return {"cars": n, "steps": steps, "resets": resets, "wall_s": wall, "steps_per_s": steps / wall}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[100, 1000])
    ap.add_argument("--steps", type=int, default=400)
    args = ap.parse_args(argv)
    print(f"{'cars':>6} {'steps':>6} {'resets':>6} {'wall s':>8} {'steps/s':>9}  target")
    for n in args.sizes:
        r = rollout(n, args.steps)
        target = 1000 if n <= 100 else 200
        print(f"{r['cars']:>6} {r['steps']:>6} {r['resets']:>6} {r['wall_s']:>8.2f} {r['steps_per_s']:>9.0f}  "
              f">= {target} {'ok' if r['steps_per_s'] >= target else 'MISSED'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
