"""IK quality and speed: ``tracks`` against ``sequential`` on smooth reachable trajectories.

The benchmark set: random smooth joint-space paths (a sum of slow sines per joint, inside the
joint limits by construction) turned into gripper poses by the float64 forward kinematics, so
every pose is reachable and a continuous solution exists. Printed side by side:

- success and the largest joint jump between consecutive poses, per mode, over the set; how
  many trajectories jump by more than 0.5 rad;
- process CPU time of a 200-pose take in ``tracks`` mode (goal: at most 2 s);
- poses per second solving takes one at a time against 20, 60 and 120 takes in one batch
  (``solve_ik_batch``; goal: at least 10x), with the solver iterations and CPU time per
  iteration that explain the ratio.

Run: ``.venv/bin/python bench/bench_ik.py [--trajectories 20] [--amplitude 0.2]``.
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np

from demoreel.pipeline.config import IkConfig
from demoreel.pipeline.robot.reachable import poses_of, smooth_joint_paths

JUMP_RAD = 0.5


def quality(targets, config: IkConfig) -> dict:
    from demoreel.pipeline.ik import max_joint_jump_rad, solve_ik

    jumps, success, cpu = [], [], []
    for p, quat in targets:
        res, stats = solve_ik(p, quat, config)
        jumps.append(max_joint_jump_rad(res.q_rad))
        success.append(res.success.mean())
        cpu.append(stats.run.cpu_s)
    jumps = np.array(jumps)
    return {
        "success": float(np.mean(success)),
        "min_success": float(np.min(success)),
        "max_jump": float(jumps.max()),
        "jumping": int((jumps > JUMP_RAD).sum()),
        "cpu_s": float(np.sum(cpu)),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trajectories", type=int, default=20)
    ap.add_argument("--amplitude", type=float, default=0.2, help="joint motion, fraction of each joint's range")
    ap.add_argument("--hard-amplitude", type=float, default=0.3, help="a second, harder set")
    ap.add_argument("--batch-takes", type=int, nargs="+", default=[20, 60, 120], help="takes of 200 poses per batch")
    args = ap.parse_args()

    from demoreel.pipeline.ik import solve_ik, solve_ik_batch

    cfg = IkConfig()
    t0 = time.process_time()
    solve_ik(*poses_of(smooth_joint_paths(1, 10, 0.1, seed=99))[0], cfg)  # parses the URDF, warms numpy up
    print(f"first call (parses the URDF, builds the kernel's constants): {time.process_time() - t0:.2f} s CPU")

    for amplitude in (args.amplitude, args.hard_amplitude):
        targets = poses_of(smooth_joint_paths(args.trajectories, (100, 200), amplitude, seed=1))
        print(
            f"\nquality: {len(targets)} smooth reachable trajectories of 100-200 poses, amplitude {amplitude} x range"
        )
        print(f"{'mode':<12}{'success':>10}{'worst take':>12}{'max jump rad':>14}{'takes > 0.5 rad':>17}{'CPU s':>8}")
        for mode in ("tracks", "sequential"):
            q = quality(targets, dataclasses.replace(cfg, mode=mode))
            print(
                f"{mode:<12}{100 * q['success']:>9.1f}%{100 * q['min_success']:>11.1f}%{q['max_jump']:>14.3f}"
                f"{q['jumping']:>11} / {len(targets):<4}{q['cpu_s']:>8.2f}"
            )

    take200 = poses_of(smooth_joint_paths(5, 200, args.amplitude, seed=2))
    cpu = []
    for p, quat in take200:
        t = time.process_time()
        solve_ik(p, quat, cfg)
        cpu.append(time.process_time() - t)
    print(
        f"\ntracks, one 200-pose take: CPU {np.median(cpu):.2f} s median, {max(cpu):.2f} s max over 5 takes (goal <= 2 s)"
    )

    # CPU time as well as wall time: the machine is shared, and CPU time is what a take costs.
    batch = poses_of(smooth_joint_paths(max(args.batch_takes), 200, args.amplitude, seed=3))
    single = batch[: min(args.batch_takes)]
    n = sum(len(p) for p, _ in single)
    t, c = time.perf_counter(), time.process_time()
    iterations = [solve_ik(p, quat, cfg)[1].run.solver_iterations for p, quat in single]
    one, one_cpu = n / (time.perf_counter() - t), n / (time.process_time() - c)
    per_iteration = {"one take at a time": (sum(iterations), n / one_cpu / sum(iterations))}
    print("\nbatching takes of 200 poses (tracks):")
    print(f"{'':<28}{'poses/s wall':>14}{'poses/s CPU':>14}{'ratio wall':>12}{'ratio CPU':>11}")
    print(f"{'one take at a time':<28}{one:>14.0f}{one_cpu:>14.0f}")
    for takes in args.batch_takes:
        some = batch[:takes]
        n = sum(len(p) for p, _ in some)
        t, c = time.perf_counter(), time.process_time()
        results, stats = solve_ik_batch(some, cfg)
        many, many_cpu = n / (time.perf_counter() - t), n / (time.process_time() - c)
        per_iteration[f"{takes} takes in one batch"] = (
            stats[0].run.solver_iterations,
            n / many_cpu / stats[0].run.solver_iterations,
        )
        ok = np.mean([r.success.mean() for r in results])
        print(
            f"{f'{takes} takes in one batch':<28}{many:>14.0f}{many_cpu:>14.0f}{many / one:>11.1f}x{many_cpu / one_cpu:>10.1f}x"
            f"   success {100 * ok:.1f}%"
        )
    print("goal: >= 10x")
    # A batch runs as many iterations as its longest take needs (restarts, backward passes),
    # and every iteration pays a fixed cost for the calls however few rows remain.
    print(f"\none take at a time: {np.mean(iterations):.0f} iterations per take (mean), {max(iterations)} max")
    print(f"{'':<28}{'iterations':>12}{'CPU ms / iteration':>20}")
    for name, (its, ms) in per_iteration.items():
        print(f"{name:<28}{its:>12}{1e3 * ms:>20.2f}")


if __name__ == "__main__":
    main()
