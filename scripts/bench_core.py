"""Time one control step of the numeric core: collision_prospect (CONE) + steering_forces.

    python scripts/bench_core.py [--repeats 30]

The scene is the paper's: a blast 2.6 m in front of a camera at 1.5 m height, fragments
flying out self-similarly (velocity proportional to the offset from the blast centre, plus
noise), sampled at several moments of the flight so the candidate count varies. Prints the
median and best time per step for 512, 10,000 and 100,000 fragments. Target: 10,000
fragments in at most 2 ms per step on a 2-core machine. ``--ground FIELD``: the ground is
the colliders (core.ground.HeightField: a 30 m floor, a flight of four 0.3 m steps between
the blast and the camera, a 1 m table beside it) instead of the plane at 0.
"""

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np

from camdodge_addon.core import ground
from camdodge_addon.core.camera import CameraModel
from camdodge_addon.core.prospect import collision_prospect
from camdodge_addon.core.steering import steering_forces

GRAVITY = np.array([0.0, 0.0, -9.81])
CAMERA_POSITION = np.array([0.0, 0.0, 1.5])
BLAST = np.array([0.0, 2.6, 1.5])
TARGET_MS = 2.0


def explosion_states(n, rng, times_s=(0.0, 0.05, 0.1, 0.2, 0.3)):
    """(positions, velocities) of n fragments at a few moments after the blast."""
    offsets = rng.uniform(-0.5, 0.5, (n, 3))
    velocities0 = 8.0 * offsets + rng.normal(0.0, 0.5, (n, 3))
    states = []
    for t in times_s:
        positions = BLAST + offsets + velocities0 * t + 0.5 * GRAVITY * t * t
        states.append((positions, velocities0 + GRAVITY * t))
    return states


def camera_model():
    matrix = np.eye(4)
    matrix[:3, :3] = np.column_stack(([1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]))
    matrix[:3, 3] = CAMERA_POSITION
    return CameraModel(matrix_world=matrix, resolution_x=1920, resolution_y=1080)


GROUND = {"ground_z": 0.0}


def colliders():
    """The FIELD ground: a 30 m floor, four steps toward the camera, a table."""
    floor = ground.box_triangles((-15, -15, -1), (15, 15, 0))
    steps = [ground.box_triangles((-2, 0.8 + 0.3 * i, 0), (2, 1.1 + 0.3 * i, 0.3 * (i + 1)))
             for i in range(4)]  # fmt: skip
    table = ground.box_triangles((1.5, 2, 0.95), (3, 3.5, 1.0))
    return ground.from_solids([floor, *steps, table])


def control_step(positions, velocities, camera, masses):
    candidate, tau_c = collision_prospect(
        positions,
        velocities,
        CAMERA_POSITION,
        camera_speed=1.0,
        gravity=GRAVITY,
        **GROUND,
        safety_radius=0.44,
        fragment_radius=0.06,
        mode="CONE",
    )
    steering_forces(positions, candidate, tau_c, camera, k=3.0, masses=masses, cap=60.0)
    return int(candidate.sum())


def bench(n, repeats, rng):
    states = explosion_states(n, rng)
    camera = camera_model()
    masses = rng.uniform(0.5, 2.0, n)
    times = []
    counts = []
    for _ in range(repeats):
        for positions, velocities in states:
            start = time.perf_counter()
            counts.append(control_step(positions, velocities, camera, masses))
            times.append(time.perf_counter() - start)
    return np.median(times) * 1e3, np.min(times) * 1e3, int(np.mean(counts))


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=30)
    parser.add_argument("--ground", choices=("PLANE", "FIELD"), default="PLANE")
    args = parser.parse_args(argv)
    if args.ground == "FIELD":
        start = time.perf_counter()
        GROUND["ground_z"] = colliders()
        print(f"height field built in {1e3 * (time.perf_counter() - start):.1f} ms")
    rng = np.random.default_rng(0)
    control_step(*explosion_states(64, rng)[0], camera_model(), np.ones(64))  # warm-up
    print(f"control step = collision_prospect(CONE) + steering_forces, ground {args.ground}")
    print(f"{'fragments':>10} {'median ms':>10} {'best ms':>8} {'candidates':>11}")
    result = {}
    for n in (512, 10_000, 100_000):
        repeats = max(3, args.repeats // 10) if n > 20_000 else args.repeats
        median_ms, best_ms, candidates = bench(n, repeats, rng)
        result[n] = median_ms
        print(f"{n:>10} {median_ms:>10.3f} {best_ms:>8.3f} {candidates:>11}")
    verdict = "meets" if result[10_000] <= TARGET_MS else "MISSES"
    print(f"10,000 fragments: {result[10_000]:.3f} ms median, {verdict} the {TARGET_MS} ms target")
    return 0


if __name__ == "__main__":
    sys.exit(main())
