"""One control step, bpy-free: collision prospect and steering push (``ControlStep``); what
a step knows of the shot is ``core.step_settings``, the replay of a baked shot
``core.replay``.

The controller of the steered pass and of live mode, the danger screening (``core.danger``)
and the replay of a baked shot's candidates all call these, so they see the same thing:

- ``step_settings.end_velocities``: Bullet stores no velocities, so they come from the last
  two positions. A finite difference is the mean velocity over the step; Bullet's n
  semi-implicit substeps end it faster by a*dt*(n-1)/(2n) for the acceleration a of that
  step (gravity plus push).
- ``ControlStep``: per step, which fragments have come to rest (``core.extent``), which
  are collision candidates (``core.prospect``; the near-clip box of ``core.nearclip`` too,
  where it reaches past the protected sphere) and the push each candidate gets
  (``core.steering``), given too to what is in contact ahead of a push near its cap
  (``carry_contacts``).

A fragment's lowest point is its real extent below its centre in its current orientation
(``core.extent.lowest_depths`` from its world matrix and support points); without support
points the centre stands for it (the longest flight: the safe side).
"""

from dataclasses import dataclass, field

import numpy as np

from .camera import camera_axes
from .carry import carry_contacts
from .escape import RESCUE_CEILING_MPS2
from .least_push import LeastPush
from .nearclip import (
    NearClipBox,
    clip_candidates,
    escape_acceleration,
)
from .resting import rest_escape, rest_prospect
from .steering import Arcs, checked_edge_weights, ground_blocked, impact_points, steer_rows
from .step_settings import StepSettings, extents, landed, off_the_floor, room_below, sliding
from .tracker import ProspectTracker

# A near-clip box candidate is pushed at least this many times the sideways acceleration
# that would just clear the box (k / tau_c alone comes too late for a frame-wide slab).
CLIP_ESCAPE_FACTOR = 2.0


@dataclass
class ControlStep:
    """The state one shot's control carries from step to step (the candidates' history)."""

    settings: StepSettings
    count: int
    tracker: ProspectTracker = field(init=False)
    grounded: np.ndarray = field(init=False)
    #: (N,) bool: the candidates whose last push was at the floor (tau_c below the floor)
    floored: np.ndarray = field(init=False)
    #: (N,) the least sideways acceleration that would have kept each fragment out of what
    #: it was predicted to enter, at its best step (m/s^2; inf: never a candidate)
    needed: np.ndarray = field(init=False)
    #: (N,) bool: already inside the protected region the first time it was predicted
    inside_at_start: np.ndarray = field(init=False)

    def __post_init__(self):
        self.tracker = ProspectTracker(
            self.count, paper_bookkeeping=self.settings.paper_bookkeeping
        )
        self.grounded = np.zeros(self.count, dtype=bool)
        self.floored = np.zeros(self.count, dtype=bool)
        # (camera, its clip box, its edges into the floor or None: not yet worked out) of
        # the last candidates
        self.clip_boxes = (None, None, None)
        self._edge_weights = checked_edge_weights(self.settings.edge_weights)
        self.needed = np.full(self.count, np.inf)
        self.clip_escape = np.zeros(self.count)
        self.inside_at_start = np.zeros(self.count, dtype=bool)
        self._seen = np.zeros(self.count, dtype=bool)
        #: (N,) bool: this step's candidates at rest in the camera's path (core.resting),
        #: and the least push each needs (m/s^2)
        self.resting = np.zeros(self.count, dtype=bool)
        self.rest_floor = np.zeros(self.count)
        #: the escape's choice and memory (core.least_push); (N,) bool: this step's pushes
        #: past the cap (never hit), and their accelerations (m/s^2)
        self.escape = LeastPush(self.settings, self.count)
        self.rescued = np.zeros(self.count, dtype=bool)
        self.rescue_accel = np.zeros(self.count)
        #: (N,) bool the fragments a push moves (the actuated ones), None: all
        self.actuated = None

    def candidates(
        self, positions, velocities, camera_position, horizon, camera_path=None, *,
        linear=None, free=None, camera=None, windows=None, rest_path=None,
    ):  # fmt: skip
        """(candidate (N,) bool, tau_c (N,) s) for the state at one step.

        ``linear`` (N,3,3): the fragments' world matrices without translation, for their
        real lowest points; ``free`` (N,) bool: fragments already moving freely (others,
        still animated, are neither tested nor dropped); ``camera``: the CameraModel now,
        for its near-clip box (None: the protected sphere only). ``windows``: camera
        cuts, the prospect per camera window (``core.cuts.prospect_views``);
        ``self.tracker.window`` then says whose window each candidate enters first (the
        near-clip box is the camera's active now, window 0). ``rest_path``: the camera's
        known path (times (K,) s from now, positions (K,3), joined (K-1,) bool or None,
        ``core.resting``), against which debris at rest is tested; None: not tested.
        """
        s = self.settings
        depths = extents(s, linear)
        rest = landed(positions, velocities, depths, s.ground_z)
        if free is not None:
            rest &= free
        self.grounded |= rest
        tested = self.tracker.tested_mask() & ~self.grounded
        if free is not None:
            tested &= free
        sphere, tau_sphere = self._sphere_candidates(
            positions, velocities, camera_position, horizon, camera_path, depths, free, windows
        )
        box = s.clip_box(camera)
        self.clip_boxes = (camera, box, None)  # this step's, for its push (``room_below``)
        self.escape.view.update(depths=depths, box=box, horizon=horizon, track=rest_path)
        in_box, tau_box = clip_candidates(s, box, positions, velocities, depths, horizon, tested)
        if box is not None:
            self.tracker.include(in_box, tau_box)
        candidate = sphere | in_box
        tau_c = np.minimum(tau_sphere, tau_box)
        self._note_needed(positions, velocities, camera_position, camera, box, sphere,
                          tau_sphere, in_box, tau_box)  # fmt: skip
        in_way, tau_way = self._rest_candidates(positions, rest_path, free)
        if in_way.any():
            self.tracker.include(in_way, tau_way)
            candidate = candidate | in_way
            tau_c = np.minimum(tau_c, tau_way)
        first = tested & ~self._seen
        self.inside_at_start |= first & candidate & (tau_c == 0.0)
        self._seen |= tested
        return candidate, tau_c

    def _note_needed(self, positions, velocities, camera_position, camera, box, sphere,
                     tau_sphere, in_box, tau_box):  # fmt: skip
        """Keep each candidate's least escape acceleration so far (``needed``)."""
        s = self.settings
        self.clip_escape = np.zeros(self.count)
        idx = np.flatnonzero(sphere | in_box)
        if not idx.size:
            return
        floor = s.dt * s.tau_floor_frames
        state = positions[idx], velocities[idx]
        # The protected sphere as a box of no size at the lens, grown by its radius; sideways
        # is in the image plane (world axes without a camera). Out by a side the push may
        # take (the steering's: not into the floor, not by an edge weighted 0).
        axes, closed = np.eye(3), None
        if camera is not None:
            axes = np.stack(camera_axes(camera))
            closed = self._ground_blocked(camera) | (self._edge_weights == 0)
        lens = NearClipBox(np.asarray(camera_position, dtype=float), axes, 0.0, 0.0, 0.0)
        now = np.where(sphere[idx], escape_acceleration(
            *state, lens, tau_sphere[idx], gravity=s.gravity,
            radius=s.protected_radius + s.radii[idx], min_tau=floor, closed=closed,
        ), 0.0)  # fmt: skip
        if box is not None:
            clip = escape_acceleration(
                *state, box, tau_box[idx], gravity=s.gravity, radius=s.radii[idx],
                min_tau=floor, closed=closed,
            )  # fmt: skip
            clip = np.where(in_box[idx], clip, 0.0)
            now = np.maximum(now, clip)
            self.clip_escape[idx] = clip
        self.needed[idx] = np.minimum(self.needed[idx], now)

    def _rest_candidates(self, positions, rest_path, free):
        """(resting (N,) bool, tau_c (N,) s): the fragments at rest on the ground that the
        camera's known path ``rest_path`` comes within their protected radius of (once in
        its way, one stays a candidate until it is out of it, the camera there or not)."""
        s = self.settings
        before, self.resting = self.resting, np.zeros(self.count, dtype=bool)
        tau_c = np.full(self.count, np.inf)
        if rest_path is None or not s.rest_in_way:
            return self.resting, tau_c
        idx = np.flatnonzero(self.grounded if free is None else self.grounded & free)
        if not idx.size:
            return self.resting, tau_c
        times, path, joined = rest_path
        radius = s.safety_radius + s.radii[idx]
        tau, miss = rest_prospect(positions[idx], radius, times, path, joined)
        # Already inside when first seen at rest: the hit is behind it (as before, left be).
        ahead = np.isfinite(tau) & ((tau > 0.0) | before[idx])
        idx, tau, miss, radius = idx[ahead], tau[ahead], miss[ahead], radius[ahead]
        self.resting[idx] = True
        tau_c[idx] = tau
        friction = 0.0 if s.rest_friction is None else np.asarray(s.rest_friction)[idx]
        floor = s.dt * s.tau_floor_frames
        self.rest_floor = np.zeros(self.count)
        self.rest_floor[idx] = rest_escape(miss, radius, tau, friction, floor)
        self.needed[idx] = np.minimum(self.needed[idx], self.rest_floor[idx])
        return self.resting, tau_c

    def _sphere_candidates(self, positions, velocities, camera_position, horizon, camera_path,
                           depths, free, windows):  # fmt: skip
        s = self.settings
        mode = s.mode
        if mode == "PATH" and camera_path is None and windows is None:
            mode = "CONE"  # the future of a camera in a user's hands is unknown
        prospect = dict(
            camera_speed=s.camera_speed, gravity=s.gravity, ground_z=s.ground_z,
            safety_radius=s.safety_radius, mode=mode, horizon=horizon, camera_path=camera_path,
            path_margin_rate=s.path_margin_rate,
        )  # fmt: skip
        slide = sliding(s, camera_position)
        # the same prediction for the escape's costs (core.least_push)
        self.escape.view = dict(prospect=prospect, slide=slide, views=windows or [
            {"camera_position": camera_position}])  # fmt: skip
        return self.tracker.update(
            positions, velocities, camera_position, grounded=self.grounded,
            skip=None if free is None else ~free, fragment_radius=s.radii,
            fragment_extent=depths, windows=windows, slide_deceleration=slide, **prospect,
        )  # fmt: skip

    def push(self, positions, velocities, candidate, tau_c, camera, which=None):
        """(N,3) accelerations (m/s^2) steering the candidates out by their escape's edge
        (``settings.escape``: the least push, core.least_push, or the nearest edge).

        ``camera``: a CameraModel, or (camera cuts) a list of them with ``which`` (N,) the
        one each candidate would hit: it is pushed toward that camera's nearest edge."""
        s = self.settings
        floor = s.dt * s.tau_floor_frames
        tau_c = np.asarray(tau_c, dtype=np.float64)
        self.floored = candidate & (tau_c < floor)
        forces = np.zeros_like(positions, dtype=float)
        cameras = [camera] if which is None else camera
        # The sphere's escape floor needs the heading (k = 0 switches every push off); a
        # near-clip box candidate keeps the box's nearest open side (a frame-wide slab is left
        # that way or not at all).
        clear = s.escape_floor and velocities is not None and s.k > 0
        keep_edge = self.clip_escape > 0.0
        at_least = CLIP_ESCAPE_FACTOR * self.clip_escape
        just_clear = self.clip_escape  # past the cap, no more than clears the box
        masses = np.asarray(s.masses, dtype=float)
        least = s.escape == "LEAST_PUSH" and velocities is not None
        ceiling = RESCUE_CEILING_MPS2 if s.cap_policy == "NEVER_HIT" else None
        self.rescued = np.zeros(self.count, dtype=bool)
        # Debris at rest in the camera's way slides out over the floor: no arc to clear,
        # its own least push (core.resting), no push up off the floor or down into it.
        any_rest = bool(self.resting.any())
        if any_rest:
            at_least = np.where(self.resting, self.rest_floor, at_least)
            just_clear = np.where(self.resting, self.rest_floor, just_clear)
        for number, model in enumerate(cameras):
            chosen = candidate if which is None else candidate & (which == number)
            groups = [(chosen & ~self.resting, False), (chosen & self.resting, True)]
            for rows, rest in groups if any_rest else [(chosen, False)]:
                idx = np.flatnonzero(rows)
                if not idx.size:
                    continue
                tau = tau_c[idx]
                arcs = None
                if clear and not rest:
                    lens = model.matrix_world[:3, 3]
                    arcs = Arcs(positions[idx] - lens, velocities[idx], s.gravity,
                                s.safety_radius + s.radii[idx], tau, floor)  # fmt: skip
                if rest:
                    blocked = off_the_floor(model)
                else:
                    blocked = self._ground_blocked(model)
                points = positions[idx]
                if s.use_impact_point and not rest:
                    points = impact_points(points, velocities[idx], s.gravity, tau)
                blocked = np.broadcast_to(blocked, (idx.size, 4))
                edges = None
                if least and not rest:
                    edges = self.escape.choose(idx, positions, velocities, model, arcs, blocked,
                                               keep_edge[idx], masses[idx])  # fmt: skip
                chosen, directions, force, over = steer_rows(
                    points, tau, model, k=s.k, weights=self._edge_weights, min_tau=floor,
                    mass=masses[idx], floor=at_least[idx], blocked=blocked, arcs=arcs,
                    keep_edge=keep_edge[idx], cap=s.cap, cap_mode=s.cap_mode,
                    scale_by_mass=s.scale_by_mass, edges=edges, ceiling=ceiling,
                    rescue_floor=just_clear[idx],
                )  # fmt: skip
                forces[idx] += directions * force[:, None]
                self.escape.memory.note(idx, chosen)
                self.rescued[idx] = over
        if least and which is None and self.escape.mix is not None:  # the exit mix's push
            blocked = self._ground_blocked(camera)
            forces = self.escape.with_exit_pushes(
                forces, positions, velocities, camera, self.grounded, blocked
            )
        accel = carry_contacts(s, positions, velocities, forces / masses[:, None])
        if self.escape.mix is not None:  # it counts every fragment pushed (with an actuator)
            moved = accel if self.actuated is None else accel * self.actuated[:, None]
            self.escape.note_pushed(moved)
        self.rescue_accel = np.where(self.rescued, np.linalg.norm(accel, axis=1), 0.0)
        return accel

    def _ground_blocked(self, camera):
        """``ground_blocked`` for ``camera`` under its protected sphere or near-clip box:
        once a step for the camera of this step's candidates (its escape need and its push
        both read it), anew for another."""
        tested, box, blocked = self.clip_boxes
        if camera is not tested:
            box = self.settings.clip_box(camera)
        elif blocked is not None:
            return blocked
        blocked = ground_blocked(camera, room_below(self.settings, camera, box))
        if camera is tested:
            self.clip_boxes = (tested, box, blocked)
        return blocked
