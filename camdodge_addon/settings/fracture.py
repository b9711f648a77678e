"""The fracture's settings: ``FractureOptions``."""

import dataclasses

from ..errors import CamDodgeError
from .base import MAX_FRAGMENTS, _Options, setting

FRACTURE_METHODS = (
    ("VORONOI", "Voronoi", "Cells around random seed points"),
    ("GRID", "Grid", "n x n x n boxes clipped to the mesh (the paper's set-up)"),
)


def grid_size(count):
    """The n of the n x n x n grid nearest to ``count`` boxes (at least 2)."""
    return max(2, int(round(count ** (1.0 / 3.0))))


@dataclasses.dataclass
class FractureOptions(_Options):
    STAGE = "fracture"

    method: str = setting(
        "VORONOI", "Method", "How the mesh breaks: into Voronoi cells or grid boxes",
        items=FRACTURE_METHODS,
    )  # fmt: skip
    count: int = setting(
        125,
        "Fragments",
        "Number of Voronoi cells, or total boxes for Grid (rounded to n^3)",
        min=2,
        max=MAX_FRAGMENTS,
        soft_max=4096,
    )
    seed: int = setting(0, "Seed", "Same seed, same fragments", min=0)
    cluster: float = setting(
        0.0,
        "Cluster",
        "Pull seed points toward the blast centre: smaller pieces near the blast",
        min=0.0,
        max=1.0,
        subtype="FACTOR",
    )
    noise: float = setting(
        0.0,
        "Noise",
        "Jitter of seed points (grid) or of cell walls, as a share of cell size",
        min=0.0,
        max=1.0,
        subtype="FACTOR",
    )
    density: float = setting(
        1000.0,
        "Density",
        "Mass per volume in kg/m^3; each fragment gets volume x density",
        min=1e-6,
        soft_max=10000.0,
    )
    grid: int | None = setting(
        None, "Grid", "n for an n x n x n grid (overrides count)", panel=False
    )

    def check(self):
        super().check()
        grid, count = self.grid, self.count
        if grid is not None:
            if int(grid) != grid or grid < 2 or grid**3 > MAX_FRAGMENTS:
                limit = int(MAX_FRAGMENTS ** (1 / 3))
                raise CamDodgeError(f"Grid size must be a whole number from 2 to {limit}")
        elif int(count) != count or not 2 <= count <= MAX_FRAGMENTS:
            raise CamDodgeError(
                f"Fragment count must be a whole number from 2 to {MAX_FRAGMENTS} (got {count})"
            )
        if self.method == "GRID" and grid is None and grid_size(count) ** 3 > MAX_FRAGMENTS:
            raise CamDodgeError(f"A grid for {count} fragments exceeds the {MAX_FRAGMENTS} limit")
        if int(self.seed) != self.seed or self.seed < 0:
            raise CamDodgeError(f"Seed must be a whole number >= 0 (got {self.seed})")
        if not 0.0 <= self.cluster <= 1.0:
            raise CamDodgeError(f"Cluster must be between 0 and 1 (got {self.cluster})")
        if not 0.0 <= self.noise <= 1.0:
            raise CamDodgeError(f"Noise must be between 0 and 1 (got {self.noise})")
        if not self.density > 0:
            raise CamDodgeError(f"Density must be positive (got {self.density} kg/m^3)")
