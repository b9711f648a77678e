"""Steering force: push each collision candidate out through the nearest frame edge
(METHOD.md section 2).

The candidate is projected into the camera frame; the nearest of the four edges (measured in
equal units on both axes) picks the direction, the camera's world-space right, left, up or
down axis; the magnitude is k / tau_c, raised to what clearing the protected sphere takes
along that direction (``escape_along``, the escape floor) and then capped; a fragment the
cap cannot clear through its nearest edge leaves by the open edge that needs least. That is
the paper's escape (``NEAREST_EDGE``); the default least push chooses the edges beforehand
(``core.least_push``) and ``steer_rows`` takes them. Only numpy is imported.
"""

from dataclasses import dataclass

import numpy as np

from ..errors import CamDodgeError
from .camera import camera_axes, frame_aspect, project_to_frame, world_to_camera_local
from .shortfall import cap_acceleration

EDGE_RIGHT, EDGE_LEFT, EDGE_TOP, EDGE_BOTTOM, EDGE_NONE = 0, 1, 2, 3, -1
EDGE_NAMES = ("RIGHT", "LEFT", "TOP", "BOTTOM")
CAP_MODES = ("ACCELERATION", "FORCE")
# escape_along's samples of an arc's pass by the lens, and the slowest crossing it assumes
# (a fragment nearly at rest there crosses 2.5 radii of the sphere in this many seconds).
ESCAPE_SAMPLES = 40
ESCAPE_SPAN_S = 1.0
ESCAPE_ROUNDS = 4
_UNIT_SAMPLES = np.linspace(0.0, 1.0, ESCAPE_SAMPLES)


@dataclass(frozen=True)
class SteeringResult:
    """forces: (N,3) world-space force (N, newtons) to apply this step; zero for
    non-candidates. edge: (N,) int8 frame edge pushed through (0 right, 1 left, 2 top,
    3 bottom, -1 none). accel: (N,3) the resulting acceleration (m/s^2), forces / mass."""

    forces: np.ndarray
    edge: np.ndarray
    accel: np.ndarray


def checked_edge_weights(edge_weights):
    """(4,) float64 (right, left, top, bottom) weights: finite, >= 0, at least one above 0."""
    weights = np.asarray(edge_weights, dtype=np.float64)
    if weights.shape != (4,) or not np.isfinite(weights).all() or (weights < 0).any():
        raise CamDodgeError(
            "edge_weights must be four finite non-negative numbers (right, left, top, bottom)"
        )
    if not (weights > 0).any():
        raise CamDodgeError("edge_weights: at least one frame edge must have a weight above 0")
    return weights


def nearest_edge(x, y, aspect, edge_weights=(1.0, 1.0, 1.0, 1.0), blocked=None):
    """Index of the frame edge each point should leave through.

    x, y: (N,) normalized frame coordinates (-1..1 inside the frame, as project_to_frame).
    aspect: frame width / height in equal units (a number, or one per point). The distance
    to each edge is measured in units of half the frame height (x distances are scaled by
    the aspect). edge_weights
    (right, left, top, bottom) bias the choice: a point inside picks the smallest
    distance / weight; a point already past an edge (negative distance) picks the most
    negative distance * weight, i.e. keeps going out; weight 0 disables an edge.
    ``blocked`` (N,4) bool or None: edges a point may not leave through (the ground in the
    way); a point with every weighted edge blocked keeps its unblocked choice.
    Returns (N,) int8: 0 right, 1 left, 2 top, 3 bottom.
    """
    weights = checked_edge_weights(edge_weights)
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    aspect = np.asarray(aspect, dtype=np.float64)
    if not (np.all(np.isfinite(aspect)) and np.all(aspect > 0)):
        raise CamDodgeError(f"aspect must be a positive number, got {aspect}")
    return _nearest_open_edge(x, y, aspect, weights, blocked)


def _nearest_open_edge(x, y, aspect, weights, blocked):
    """``nearest_edge`` with checked arguments (``weights`` from ``checked_edge_weights``)."""
    distances = (aspect * (1.0 - x), aspect * (1.0 + x), 1.0 - y, 1.0 + y)
    scores = np.full((4,) + x.shape, np.inf)
    for index, (distance, weight) in enumerate(zip(distances, weights, strict=True)):
        if weight != 0.0:
            scores[index] = np.where(distance >= 0.0, distance / weight, distance * weight)
    return _best_open(scores, blocked)


def _best_open(scores, blocked):
    """argmin over the edges (axis 0) of ``scores`` (4,N), skipping ``blocked`` (N,4) edges
    of a point unless all its usable ones are."""
    best = np.argmin(scores, axis=0).astype(np.int8)
    if blocked is None:
        return best
    open_scores = np.where(np.asarray(blocked, dtype=bool).T, np.inf, scores)
    usable = np.isfinite(open_scores).any(axis=0)
    return np.where(usable, np.argmin(open_scores, axis=0), best).astype(np.int8)


def escape_along(offsets, velocities, gravity, axes, radius, tau_c, min_tau):
    """(N,2K) the least steady acceleration (m/s^2) along +axis and -axis of each of
    ``axes`` (K,3 unit; columns +a0, -a0, +a1, -a1, ...) that keeps each arc
    ``offsets + V t + g t^2 / 2`` (from the lens, m) outside ``radius`` (N,) over its pass
    by the lens: from the predicted entry ``tau_c`` (N,) for as long as the unpushed arc
    takes to cross the sphere, and as long as the entry took again (a push against its
    heading makes it come later; ESCAPE_SAMPLES samples).

    Pushed h = a t^2 / 2 along u by time t, the arc Q(t) is out when
    h^2 + 2 h (Q.u) + |Q|^2 - R^2 >= 0, i.e. unless h lies between the roots
    -Q.u -+ sqrt((Q.u)^2 - |Q|^2 + R^2). Where the unpushed arc is in, h must pass the
    upper root: the need is the largest such 2 h / t^2 over the samples (t at least
    ``min_tau``), raised past any sample it would push into the sphere. Exact along the
    arc up to the sampling and the window, gravity and a push against the miss included (a
    fragment that would pass just above the lens, pushed down, must cross all of it); a
    push that only delays a pass beyond the window reads too small, and the nearest edge
    (the law without the floor) is kept then."""
    axes = np.asarray(axes, dtype=np.float64)
    both = np.stack((axes, -axes), axis=1).reshape(-1, 3)  # +a0, -a0, +a1, ...
    return Arcs(offsets, velocities, gravity, radius, tau_c, min_tau).needs(both)


class Arcs:
    """The unpushed arcs of ``escape_along``, sampled once for several push directions."""

    def __init__(self, offsets, velocities, gravity, radius, tau_c, min_tau):
        tau = np.where(np.isfinite(tau_c), tau_c, 0.0)
        heading = velocities + gravity * tau[:, None]
        speed = np.maximum(np.linalg.norm(heading, axis=1), radius / ESCAPE_SPAN_S)
        # A push against the heading delays the pass: the window runs on as long again.
        span = tau + 2.5 * radius / speed
        t = np.maximum(tau[:, None] + _UNIT_SAMPLES * span[:, None], min_tau)  # (N, S)
        self.t, self.t2 = t, t * t
        self.offsets, self.velocities, self.half_g = offsets, velocities, 0.5 * gravity
        # Q(t) = D + V t + g t^2 / 2 as polynomials in t (no (N, S, 3) arcs): |Q|^2 - R^2
        # by Horner from the rows' dot products.
        dot = np.einsum
        half_g = self.half_g
        outside = (half_g @ half_g) * t + 2.0 * (velocities @ half_g)[:, None]
        outside = outside * t + (dot("ij,ij->i", velocities, velocities)
                                 + 2.0 * (offsets @ half_g))[:, None]  # fmt: skip
        outside = outside * t + 2.0 * dot("ij,ij->i", offsets, velocities)[:, None]
        self.outside = outside * t + (dot("ij,ij->i", offsets, offsets) - radius**2)[:, None]
        self.inside = self.outside < 0.0  # (N, S): in the sphere unpushed

    def take(self, rows):
        """The arcs of ``rows`` alone."""
        part = object.__new__(Arcs)
        for name in ("t", "t2", "outside", "inside", "offsets", "velocities"):
            setattr(part, name, getattr(self, name)[rows])
        part.half_g = self.half_g
        return part

    def needs(self, directions):
        """(N,D) the needs along ``directions`` (D,3), the same for every arc."""
        directions = np.asarray(directions, dtype=np.float64).T  # (3, D)
        return self._needs_along(
            self.offsets @ directions, self.velocities @ directions, self.half_g @ directions
        )

    def needs_each(self, directions):
        """(N,) the need of each arc along its own direction (N,3)."""
        dot = np.einsum
        return self._needs_along(
            dot("ij,ij->i", self.offsets, directions)[:, None],
            dot("ij,ij->i", self.velocities, directions)[:, None],
            (directions @ self.half_g)[:, None],
        )[:, 0]

    def _needs_along(self, offset_u, velocity_u, half_g_u):
        """(N,D) the needs from D.u, V.u ((N,D) each) and g.u / 2 ((D,) or (N,D))."""
        along = velocity_u[:, None] * self.t[..., None] + offset_u[:, None]
        along += np.asarray(half_g_u)[..., None, :] * self.t2[..., None]  # Q.u: (N, S, D)
        return self._needs(along, self.outside[..., None], self.inside[..., None],
                           (2.0 / self.t2)[..., None])  # fmt: skip

    @staticmethod
    def _needs(along, outside, inside, scale):
        """The needs from Q.u at the samples (along (N,S) or (N,S,D)), reduced over S."""
        # At each sample the arc is in for pushes a_low < a < a_high (an empty range where
        # the line of pushes misses the sphere; a_low < 0 when it is in unpushed).
        root = np.sqrt(np.maximum(along * along - outside, 0.0))
        a_low, a_high = (-along - root) * scale, (root - along) * scale
        need = np.where(inside, a_high, 0.0).max(axis=1)  # (max(where=) is slower)
        # That need may push the arc into the sphere elsewhere (toward the lens where it was
        # out): raise it past each such sample's a_high (a few rounds settle it).
        for _ in range(ESCAPE_ROUNDS):
            caught = (a_low < need[:, None]) & (need[:, None] < a_high)
            if not caught.any():
                break
            need = np.maximum(need, np.where(caught, a_high, 0.0).max(axis=1))
        return need


def _edge_behind(local, weights, blocked=None):
    """Edge for points behind the eye: the side their camera-space offset points to."""
    scores = np.stack((local[:, 0], -local[:, 0], local[:, 1], -local[:, 1])) * weights[:, None]
    scores[weights == 0.0] = -np.inf
    return _best_open(-scores, blocked)


def ground_blocked(camera, room_below):
    """(4,) bool: the frame edges (right, left, top, bottom) whose push points into the
    ground when the camera's protected sphere reaches into it (``room_below`` < 0: metres
    from the sphere's bottom down to the ground under the lens).

    A camera low over the floor cannot be dodged underneath: debris pushed out through the
    bottom edge is driven into the floor and slides on into the lens. An edge counts as
    downward when its push is within 60 degrees of straight down. A camera higher up
    (pillar_crane's crane starts 25 cm above its sphere's reach) keeps every edge: it may
    rise, and up would then be the wrong way.
    """
    right, up, _ = camera_axes(camera)
    return edges_into_ground(right[2], up[2], room_below)


def edges_into_ground(right_z, up_z, room_below):
    """(..., 4) bool, ``ground_blocked``'s rule from the world Z of the camera's unit right
    and up axes and the room under its protected sphere (scalars or arrays alike)."""
    right_z, up_z = np.asarray(right_z, dtype=np.float64), np.asarray(up_z, dtype=np.float64)
    downward = -np.stack((right_z, -right_z, up_z, -up_z), axis=-1) > 0.5  # world Z is up
    return downward & (np.asarray(room_below, dtype=np.float64) < 0.0)[..., None]


def steering_forces(
    positions,
    candidate,
    tau_c,
    camera,
    *,
    k,
    masses=None,
    scale_by_mass=True,
    cap=60.0,
    cap_mode="ACCELERATION",
    use_impact_point=False,
    velocities=None,
    gravity=None,
    edge_weights=(1.0, 1.0, 1.0, 1.0),
    min_tau=1.0 / 24.0,
    at_least=0.0,
    blocked=None,
    clear_radius=None,
    keep_edge=None,
):
    """World-space steering forces for the collision candidates.

    positions: (N,3) fragment centres (m). candidate: (N,) bool. tau_c: (N,) seconds to the
    predicted entry (as collision_prospect returns). camera: core.camera.CameraModel.
    k: steering constant: with scale_by_mass the acceleration is k / tau (k in m/s), so the
    force is mass * k / tau; without it the force is k / tau newtons (the paper).
    masses: (N,) kg or a scalar; None means 1 kg. tau is max(tau_c, min_tau) (s), so the
    push stays finite at contact. cap: limit on |acceleration| (m/s^2, cap_mode
    "ACCELERATION") or |force| (N, "FORCE"); None disables it.
    use_impact_point: choose the edge from the predicted position P + V tau_c + g tau_c^2/2
    (needs velocities (N,3) m/s and gravity (3,) m/s^2) instead of the current position.
    edge_weights: (right, left, top, bottom) bias, see nearest_edge. Points behind the camera
    use the side their camera-space offset points to. at_least: (N,) or scalar acceleration
    (m/s^2) the push is raised to before the cap (the near-clip box's escape). blocked:
    (4,) or (N,4) bool edges a fragment may not leave through (``ground_blocked``), or None.
    clear_radius: (N,) or scalar m, or None: the push is raised (before the cap) to the
    least steady acceleration along its direction that keeps the fragment that far from the
    lens (``escape_along``; needs velocities and gravity): k / tau, gentle while the impact
    is far, can grow too late under a cap. A fragment the cap cannot push clear through its
    nearest edge leaves through the open edge that needs least (one dropping onto the lens
    from above is not held up against gravity, but pushed aside). keep_edge: (N,) bool or
    None, the fragments that keep their nearest edge whatever it needs.
    Returns SteeringResult(forces (N,3) N, edge (N,) int8, accel (N,3) m/s^2).
    """
    positions = np.asarray(positions, dtype=np.float64)
    if positions.ndim != 2 or positions.shape[1] != 3:
        raise CamDodgeError(f"positions must have shape (N, 3), got {positions.shape}")
    n = positions.shape[0]
    candidate = np.asarray(candidate, dtype=bool)
    tau_c = np.asarray(tau_c, dtype=np.float64)
    if candidate.shape != (n,) or tau_c.shape != (n,):
        raise CamDodgeError(
            f"candidate and tau_c must have shape ({n},), got {candidate.shape} and {tau_c.shape}"
        )
    if cap_mode not in CAP_MODES:
        raise CamDodgeError(f"cap_mode must be ACCELERATION or FORCE, got {cap_mode!r}")
    k = float(k)
    min_tau = float(min_tau)
    if not (np.isfinite(k) and k >= 0) or not (np.isfinite(min_tau) and min_tau > 0):
        raise CamDodgeError("k must be a finite number >= 0 and min_tau a positive time (s)")
    if cap is not None:
        cap = float(cap)
        if np.isnan(cap) or cap < 0:
            raise CamDodgeError(f"cap must be >= 0 or None, got {cap}")
    weights = checked_edge_weights(edge_weights)
    mass = 1.0 if masses is None else np.asarray(masses, dtype=np.float64)
    if np.ndim(mass) not in (0, 1) or (np.ndim(mass) == 1 and mass.shape != (n,)):
        raise CamDodgeError(f"masses must be a scalar or have shape ({n},)")
    if not np.all(np.isfinite(mass)) or np.any(mass <= 0):
        raise CamDodgeError("masses must be finite and positive")

    idx = np.flatnonzero(candidate)
    forces = np.zeros((n, 3))
    accel = np.zeros((n, 3))
    edge = np.full(n, EDGE_NONE, dtype=np.int8)
    if not idx.size:
        return SteeringResult(forces, edge, accel)
    points = positions[idx]
    if not np.isfinite(points).all():
        raise CamDodgeError("positions of candidates contain NaN or infinite values")
    tau_candidate = tau_c[idx]
    if np.isnan(tau_candidate).any():
        raise CamDodgeError("tau_c contains NaN for candidates")
    if use_impact_point:
        if velocities is None or gravity is None:
            raise CamDodgeError("use_impact_point needs velocities (N,3) and gravity (3,)")
        velocities = np.asarray(velocities, dtype=np.float64)
        gravity = np.asarray(gravity, dtype=np.float64)
        if velocities.shape != (n, 3) or gravity.shape != (3,):
            raise CamDodgeError(
                f"velocities must be ({n}, 3) and gravity (3,), got "
                f"{velocities.shape} and {gravity.shape}"
            )
        points = impact_points(points, velocities[idx], gravity, tau_candidate)
        if not np.isfinite(points).all():
            raise CamDodgeError("velocities or gravity contain NaN or infinite values")

    if blocked is not None:  # (4,) for all, or (N,4) per fragment
        blocked = np.broadcast_to(np.asarray(blocked, dtype=bool), (n, 4))[idx]
    mass_c = mass if np.ndim(mass) == 0 else mass[idx]
    arcs = None
    if clear_radius is not None:
        if velocities is None or gravity is None:
            raise CamDodgeError("clear_radius needs velocities (N,3) and gravity (3,)")
        radius = np.broadcast_to(np.asarray(clear_radius, dtype=np.float64), (n,))[idx]
        lens = np.asarray(camera.matrix_world, dtype=np.float64)[:3, 3]
        arcs = Arcs(
            positions[idx] - lens, np.asarray(velocities, dtype=np.float64)[idx],
            np.asarray(gravity, dtype=np.float64), radius, tau_candidate, min_tau,
        )  # fmt: skip
    chosen, directions, force_mag, _ = steer_rows(
        points, tau_candidate, camera, k=k, weights=weights, min_tau=min_tau, mass=mass_c,
        floor=np.broadcast_to(np.asarray(at_least, dtype=np.float64), (n,))[idx],
        blocked=blocked, arcs=arcs, cap=cap, cap_mode=cap_mode, scale_by_mass=scale_by_mass,
        keep_edge=None if keep_edge is None else np.asarray(keep_edge, dtype=bool)[idx],
    )  # fmt: skip
    forces[idx] = directions * force_mag[:, None]
    accel[idx] = forces[idx] / np.broadcast_to(mass_c, tau_candidate.shape)[:, None]
    edge[idx] = chosen
    return SteeringResult(forces, edge, accel)


def impact_points(points, velocities, gravity, tau_c):
    """(C,3) where each arc from ``points`` (C,3) is at its entry ``tau_c`` (C,) (its
    start where that is inf)."""
    lead = np.where(np.isfinite(tau_c), tau_c, 0.0)[:, None]
    return points + velocities * lead + 0.5 * gravity * lead**2


def steer_rows(
    points, tau, camera, *, k, weights, min_tau, mass, floor, blocked, arcs, keep_edge, cap,
    cap_mode, scale_by_mass, edges=None, ceiling=None, rescue_floor=None,
):  # fmt: skip
    """``steering_forces`` for its candidates alone, with checked arguments (the control
    step's hot path calls it directly: a frame handler's cost is its count of numpy calls).

    ``points`` (C,3) where each edge is chosen from, ``tau`` (C,) s to the entry, ``mass``
    a scalar or (C,), ``floor`` (C,) the least push, ``blocked`` (C,4) bool or None,
    ``arcs`` the candidates' ``Arcs`` (the escape floor) or None, ``keep_edge`` (C,) bool
    or None; ``weights`` checked by ``checked_edge_weights``; the rest as ``steering_forces``.
    ``edges`` (C,) int8 or None: edges already chosen (``core.escape``, the least push; -1:
    the nearest edge's rule for that row); ``ceiling`` m/s^2 or None: a fragment whose
    edge needs more than the cap to clear the sphere (or its ``floor``, the near-clip
    box's) is pushed past it, as hard as it needs up to the ceiling (None: the cap holds);
    ``rescue_floor`` (C,) or None: that floor past the cap (None: ``floor``; the near-clip
    box's: what just clears it, not the margin of twice that).
    Returns (edge (C,) int8, direction (C,3) unit, force magnitude (C,), rescued (C,) bool:
    pushed past the cap).
    """
    right, up, _ = camera_axes(camera)
    preset = None if edges is None else np.asarray(edges) >= 0
    if preset is not None and preset.all():
        chosen = np.asarray(edges, dtype=np.int8).copy()
    else:
        x, y, depth = project_to_frame(points, camera)
        chosen = _nearest_open_edge(x, y, frame_aspect(camera), weights, blocked)
        behind = depth <= 0.0 if camera.type == "PERSP" else np.zeros(depth.shape, dtype=bool)
        if behind.any():
            local = world_to_camera_local(points[behind], camera)
            chosen[behind] = _edge_behind(
                local, weights, None if blocked is None else blocked[behind]
            )
        if preset is not None:
            chosen = np.where(preset, edges, chosen).astype(np.int8)

    axes = np.stack((right, -right, up, -up))  # (4,3) unit vectors, one per edge
    magnitude = k / np.maximum(tau, min_tau)  # acceleration or force, see below
    rescued = np.zeros(tau.shape, dtype=bool)
    if arcs is not None:
        limit = np.broadcast_to(cap_acceleration(cap, cap_mode, mass), tau.shape)
        need = arcs.needs_each(axes[chosen])
        # Too much for the cap through the nearest edge: the open edge that needs least
        # (an edge chosen beforehand has been chosen so already).
        over = need > limit
        if keep_edge is not None:
            over &= ~keep_edge
        if preset is not None:
            over &= ~preset
        if over.any():
            rows = np.flatnonzero(over)
            needs = arcs.take(rows).needs(axes)  # (R,4)
            closed = (needs > limit[rows, None]) | (weights == 0.0)
            if blocked is not None:
                closed |= blocked[rows]
            open_needs = np.where(closed, np.inf, needs)
            some = np.isfinite(open_needs).any(axis=1)
            best = open_needs.argmin(axis=1)
            chosen[rows[some]] = best[some]
            need[rows[some]] = needs[some, best[some]]
        least, floor = floor, np.maximum(floor, need)
        if ceiling is not None:  # the need of the sphere, or of the near-clip box's floor
            least = np.maximum(least if rescue_floor is None else rescue_floor, need)
            rescued = least > limit
    directions = axes[chosen]  # (C,3)
    magnitude = np.maximum(magnitude, floor if scale_by_mass else floor * mass)
    if scale_by_mass:
        accel_mag = magnitude
        if cap is not None and cap_mode == "ACCELERATION":
            accel_mag = np.minimum(accel_mag, cap)
        force_mag = accel_mag * mass
        if cap is not None and cap_mode == "FORCE":
            force_mag = np.minimum(force_mag, cap)
    else:
        force_mag = magnitude
        if cap is not None and cap_mode == "FORCE":
            force_mag = np.minimum(force_mag, cap)
        if cap is not None and cap_mode == "ACCELERATION":
            force_mag = np.minimum(force_mag, cap * mass)
    force_mag = np.broadcast_to(force_mag, tau.shape)
    if rescued.any():  # past the cap, as hard as the escape needs, up to the ceiling
        rescue = np.minimum(least, ceiling) * mass
        force_mag = np.where(rescued, np.maximum(force_mag, rescue), force_mag)
    return chosen, directions, force_mag, rescued
