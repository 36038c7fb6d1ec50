"""Write the example recordings of scenarios/recorded/ (or your own copies of them).

``panda_logged.csv``: a joint trajectory as a real Panda's log looks: a pick-and-place motion
(minimum-jerk moves through three postures, with pauses), sampled at about 100 Hz with jitter
(+-3 ms) and dropped samples (2 %), positions with encoder-like noise (0.2 mrad) and
velocities with estimation noise (5 mrad/s), its clock starting at 12.345 s.
``panda_tcp.csv``: the hand's pose on a logged pick-and-place path (down, across while turning
20 deg about the vertical, up, back), positions with 0.2 mm of noise and quaternions.

    python examples/recorded_trajectory.py --out scenarios/recorded
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

import numpy as np
import pinocchio as pin

from cobot_uk.robots import load_robot
from cobot_uk.scenario.tasks import home_pose


def min_jerk(t: np.ndarray, moves: list[tuple[float, float, np.ndarray]], start: np.ndarray):
    """Position and velocity through minimum-jerk ``moves`` (start time, duration, target)."""
    q, qd = np.tile(start, (len(t), 1)), np.zeros((len(t), len(start)))
    here = start
    for t0, T, goal in moves:
        tau = np.clip((t - t0) / T, 0.0, 1.0)[:, None]
        q += (goal - here) * (10 * tau**3 - 15 * tau**4 + 6 * tau**5)
        qd += (goal - here) * 30 * tau**2 * (1 - tau) ** 2 / T
        here = goal
    return q, qd


def log_times(rng: np.random.Generator, duration: float, period: float = 0.01) -> np.ndarray:
    """Sample times of a logger at ``1 / period`` with jitter and dropped samples."""
    t = np.arange(0.0, duration + 1e-9, period)
    t[1:-1] += rng.uniform(-0.3 * period, 0.3 * period, len(t) - 2)
    keep = np.ones(len(t), bool)
    keep[1:-1] = rng.uniform(size=len(t) - 2) > 0.02
    return t[keep]


def write_csv(path: Path, header: list[str], rows: np.ndarray, digits: int = 6) -> None:
    with path.open("w", newline="") as fh:
        out = csv.writer(fh)
        out.writerow(header)
        out.writerows([[f"{x:.{digits}f}" for x in row] for row in rows])


def joint_log(rng: np.random.Generator) -> tuple[list[str], np.ndarray]:
    robot = load_robot("panda")
    home = robot.home
    a = home + np.array([0.5, 0.3, 0.0, 0.4, 0.0, -0.1, 0.3])
    b = home + np.array([-0.5, 0.25, 0.1, 0.35, 0.0, -0.1, -0.3])
    moves = [(0.3, 1.5, a), (2.1, 1.8, b), (4.2, 1.5, home)]
    t = log_times(rng, 6.0)
    q, qd = min_jerk(t, moves, home)
    q += rng.normal(0.0, 2e-4, q.shape)
    qd += rng.normal(0.0, 5e-3, qd.shape)
    header = ["time", *robot.joint_names, *(f"{j}_vel" for j in robot.joint_names)]
    return header, np.column_stack([t + 12.345, q, qd])


def tcp_log(rng: np.random.Generator) -> tuple[list[str], np.ndarray]:
    robot = load_robot("panda")
    p0, R0 = home_pose(robot, robot.ee_frame)
    down = p0 + np.array([0.0, 0.0, -0.08])
    across = down + np.array([0.0, 0.12, 0.0])
    up = across + np.array([0.0, 0.0, 0.08])
    moves = [(0.3, 1.2, down), (1.8, 1.8, across), (3.9, 1.2, up), (5.4, 1.8, p0)]
    t = log_times(rng, 7.5)
    p, _ = min_jerk(t, moves, p0)
    turn, _ = min_jerk(t, [(1.8, 1.8, np.array([np.deg2rad(20.0)])),
                           (5.4, 1.8, np.array([0.0]))], np.zeros(1))  # fmt: skip
    quats = []
    for angle in turn[:, 0]:
        R = pin.exp3(np.array([0.0, 0.0, angle])) @ R0
        x, y, z, w = pin.Quaternion(R).coeffs()
        quats.append([w, x, y, z])
    p += rng.normal(0.0, 2e-4, p.shape)
    return ["time", "x", "y", "z", "qw", "qx", "qy", "qz"], np.column_stack([t, p, quats])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", type=Path, default=Path("scenarios/recorded"))
    parser.add_argument("--seed", type=int, default=7)
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(args.seed)
    write_csv(args.out / "panda_logged.csv", *joint_log(rng))
    write_csv(args.out / "panda_tcp.csv", *tcp_log(rng))
    print(f"wrote {args.out / 'panda_logged.csv'} and {args.out / 'panda_tcp.csv'}")


if __name__ == "__main__":
    main()
