"""The controller: steers a shot's fragments through their motors, one simulated frame at a time.

It runs in ``frame_change_pre`` (the dodge's steered pass and live mode, see
``session.frame_change_pre``). In the handler of frame f the fragments still show frame
f-1; the controller reads them in bulk, estimates velocities from the last two positions,
runs the core's control step (``core.control``) and keys the motors of the fragments in
danger for the step into frame f. The keys stay, so a plain bake reproduces the pass.
"""

import numpy as np

from ..blender.camera import active_camera_at, current_camera_model
from ..blender.effectors import field_tracks, unpredicted_warning
from ..blender.states import StateReader
from ..blender.world import cache_range, scene_fps
from ..core import control, cuts, effectors, metrics, shortfall
from ..core.step_settings import end_velocities

#: Live mode: debris at rest is tested against where the camera gets to in this many
#: seconds if it moves on as it moves now (its future is the artist's hand).
LIVE_REST_LOOKAHEAD_S = 1.0


class Controller:
    """Steers ``shot.fragments`` through ``bank`` with settings.DodgeOptions ``options``."""

    def __init__(
        self, shot, bank, options, *, camera_speed, live=False, camera_path=None, pool=None
    ):  # fmt: skip
        scene = shot.scene
        self.scene = scene
        self.camera = shot.camera
        self.fragments = shot.fragments
        self.bank = bank
        self.options = options
        self.live = live
        self.frame_start, self.frame_end = cache_range(scene)
        self.camera_speed = camera_speed
        self.camera_path = camera_path  # (frames (F,), positions (F,3)) or None
        # Debris at rest in the camera's way is pushed aside (core.resting, ``_rest_path``):
        # the steered pass's path joins its frames but at a cut (``shot.active``, not the
        # track, which live mode does not read: resuming it in a frame handler must not).
        active = None if live or len(shot.cameras) < 2 else np.asarray(shot.active)
        self.rest_joins = None if active is None else active[1:] == active[:-1]
        # Camera cuts (timeline markers): the baked pass predicts per camera window from
        # the known track; live mode takes the camera active now (``_camera_now``).
        self.shot = shot
        self.follows_cuts = shot.active is not None and len(shot.cameras) > 1
        self.reader = StateReader(shot, pool)  # pool: blender.states.smallest_pool by default
        self.masses = shot.masses
        self.fps = shot.fps
        self.dt = 1.0 / self.fps
        self.substeps = shot.substeps
        self.gravity = shot.gravity
        self.step_settings = shot.step_settings(options, camera_speed)
        # Each body is animated (kinematic) through its kinematic end (explode's hand-off
        # through blast+1, an artist's animated-to-dynamic switch wherever it is keyed); its
        # first free step, into the frame after, is the first one steered.
        self.kinematic_ends = np.maximum(shot.kinematic_ends, self.frame_start + 1)
        # (live mode may have no fragment to steer: none flies toward the camera's reach)
        ends = self.kinematic_ends
        self.kinematic_end = int(ends.min()) if len(ends) else self.frame_start + 1
        row_of = {f.name: i for i, f in enumerate(bank.fragments)}
        self.bank_rows = np.array([row_of.get(o.name, -1) for o in shot.fragments], dtype=int)
        self.actuated = self.bank_rows >= 0
        # Live mode's usual case: the bank holds the fragments, in order (no gather a frame)
        self.bank_in_order = np.array_equal(self.bank_rows, np.arange(len(bank.fragments)))
        # Live mode: the rigid body world's size, for the edit handler to notice a steered
        # fragment deleted by hand (ui/handlers.py)
        world = scene.rigidbody_world.collection
        self.world_count = len(world.objects) if live and world is not None else None
        # (frame, exception) of the first error in this controller's frame handler: Blender
        # prints it and bakes (or plays) on, so the dodge checks this after its bake (a pass
        # with a frame unsteered must not pass for the dodge's), and the tests look at it
        self.failure = None
        self.warnings = []  # what the artist should know (Start Live reports them)
        # The artist's force fields (core.effectors): their push still to come is folded
        # into the state the prediction starts from, their last one into the velocities.
        self.fields, unpredicted = field_tracks(scene, self.frame_start, self.frame_end)
        self.field_fps = scene_fps(scene)  # Blender's field force is over this
        if unpredicted:
            self.warnings.append(unpredicted_warning(unpredicted))
        self.reset()

    def reset(self):
        n = len(self.fragments)
        self.step = control.ControlStep(self.step_settings, n)
        self.step.actuated = self.actuated  # what a push can move (the exit mix counts it)
        self.last_frame = None
        self.last_positions = None
        self.last_velocities = None
        self.last_linear = None
        self.last_lens = None  # live mode: (frame, camera, lens position) of the last step
        self.candidates_per_frame = {}
        # velocity added by pushes at the floor of k / max(tau_c, floor): impact near or now
        self.floor_dv = 0.0
        # frame f -> (N,3) acceleration keyed at f, acting on the step from f-1 into f
        self.pushes = {}
        self.unactuated = np.zeros(n, dtype=bool)
        self.ever_candidate = np.zeros(n, dtype=bool)  # for the overlay (stages/marks.py)
        # pushes past the cap (cap_policy NEVER_HIT): each fragment's peak (m/s^2), its
        # first and last frame so pushed (-1: never) and where it was at the first
        self.rescue_peak = np.zeros(n)
        self.rescue_frames = np.full((n, 2), -1, dtype=int)
        self.rescue_where = np.zeros((n, 3))
        self.bank.reset_keys()

    def on_frame_change_pre(self, scene):
        """One frame's step (``_step``); its first error is kept in ``failure`` and raised."""
        try:
            self._step(scene)
        except Exception as error:
            self.failure = self.failure or (scene.frame_current, error)
            raise

    def _step(self, scene):
        frame = scene.frame_current
        if not self.live and self.last_frame is not None and self.last_frame >= self.frame_end:
            # The steered pass is over: the bake's return to the artist's frame (the cache
            # start when the cache begins at the scene's first frame) must not reset its keys.
            return
        if frame <= self.frame_start or frame == self.last_frame:
            if frame <= self.frame_start:
                self.reset()
                self.last_frame = frame
                self.last_positions, self.last_linear = self.reader.state()
            return
        if self.last_frame is None or frame != self.last_frame + 1 or frame > self.frame_end:
            return  # a jump: Bullet does not simulate it, so neither do we
        positions, linear = self.reader.state()  # the state of frame - 1
        dynamic = (frame - 1 > self.kinematic_ends)[:, None]  # the last step was a free one
        gravity, pushes = self.gravity, self.pushes.get(frame - 1, 0.0)
        if self.fields:  # the fields' push over that step, from where the bodies were
            pushes = pushes + effectors.accelerations(
                self.fields, frame - 1, self.last_positions, self.last_velocities,
                self.masses, self.field_fps,
            )  # fmt: skip
        if not dynamic.all():  # still animated: no gravity, no push over that step
            gravity, pushes = np.where(dynamic, gravity, 0.0), np.where(dynamic, pushes, 0.0)
        velocities = end_velocities(
            self.last_positions, positions, self.fps, gravity=gravity, substeps=self.substeps,
            pushes=pushes,
        )  # fmt: skip
        self.last_frame, self.last_positions, self.last_linear = frame, positions, linear
        self.last_velocities = velocities
        if frame - 1 < self.kinematic_end:
            return
        if self.fields:  # the push still to come, folded into the predicted state
            positions, velocities = effectors.pending(
                self.fields, frame, positions, velocities, self.masses, self.field_fps,
                self.dt, self.substeps,
            )  # fmt: skip
        self.control(frame, positions, velocities)

    def control(self, frame, positions, velocities):
        """Decide the push over the step into ``frame`` from the state of frame-1; key it.

        A motor value keyed at ``frame`` acts on the step from frame-1 into ``frame``
        (blender/motors.py), so the push starts at once. Returns the (N,3) accelerations.
        """
        horizon = max((self.frame_end - (frame - 1)) * self.dt, self.dt)
        index = frame - 1 - int(self.shot.frames[0])
        if self.follows_cuts and not self.live and 0 <= index < len(self.shot.frames):
            # The markers are known: each camera active within the horizon, in its window.
            track = self.shot.track
            windows, views = cuts.prospect_views(
                track.active, index, self.dt, track.stacked_positions(),
                path=self.options.mode == "PATH",
            )  # fmt: skip
            candidate, tau_c = self.step.candidates(
                positions, velocities, track.positions[index], horizon,
                linear=self.last_linear, free=self._free(frame), windows=views,
                camera=track.models[index], rest_path=self._rest_path(frame),
            )  # fmt: skip
            models = [track.views[w.camera].models[w.first] for w in windows]
            which = self.step.tracker.window
            self.candidates_per_frame[frame - 1] = int(candidate.sum())
            accel = self.step.push(positions, velocities, candidate, tau_c, models, which)
        else:
            shown = self._camera_now(frame - 1)
            camera = current_camera_model(shown, self.scene)
            camera_path = None
            if self.options.mode == "PATH" and self.camera_path is not None:
                frames, points = self.camera_path
                ahead = frames >= frame - 1
                camera_path = ((frames[ahead] - (frame - 1)) * self.dt, points[ahead])
            candidate, tau_c = self.step.candidates(
                positions, velocities, camera.matrix_world[:3, 3], horizon, camera_path,
                linear=self.last_linear, free=self._free(frame), camera=camera,
                rest_path=self._rest_path(frame, camera, shown),
            )  # fmt: skip
            self.candidates_per_frame[frame - 1] = int(candidate.sum())
            accel = self.step.push(positions, velocities, candidate, tau_c, camera)
        actuated = self.actuated
        accel[~actuated] = 0.0
        self.unactuated |= candidate & ~actuated
        self.ever_candidate |= candidate
        self.floor_dv += float(np.linalg.norm(accel[self.step.floored], axis=1).sum()) * self.dt
        if self.bank_in_order:
            bank_forces = accel * self.masses[:, None]
        else:
            bank_forces = np.zeros((len(self.bank.fragments), 3))
            bank_forces[self.bank_rows[actuated]] = accel[actuated] * self.masses[actuated, None]
        self.bank.write(frame, bank_forces)
        self.pushes[frame] = accel
        self._note_rescue(frame, positions)
        return accel

    def _note_rescue(self, frame, positions):
        """Keep the pushes past the cap of this step (``ControlStep.rescued``)."""
        rows = np.flatnonzero(self.step.rescued & self.actuated)
        if not rows.size:
            return
        first = rows[self.rescue_frames[rows, 0] < 0]
        self.rescue_frames[first, 0] = frame
        self.rescue_where[first] = positions[first]
        self.rescue_frames[rows, 1] = frame
        self.rescue_peak[rows] = np.maximum(self.rescue_peak[rows], self.step.rescue_accel[rows])

    def rescues(self):
        """[dict(index, peak_mps2, frames=(first, last), position)] of the fragments pushed
        past the cap, the hardest first."""
        rows = np.flatnonzero(self.rescue_frames[:, 0] >= 0)
        rows = rows[np.argsort(-self.rescue_peak[rows], kind="stable")]
        return [
            {"index": int(i), "peak_mps2": float(self.rescue_peak[i]),
             "frames": tuple(int(f) for f in self.rescue_frames[i]),
             "position": tuple(float(x) for x in self.rescue_where[i])}
            for i in rows
        ]  # fmt: skip

    def escape_changes(self):
        """How many times a push went out by another edge than the one before it."""
        return self.step.escape.memory.total_changes

    def _rest_path(self, frame, camera=None, shown=None):
        """The camera's path from the state of frame-1 on, for debris at rest in its way
        (``ControlStep.candidates``): (times (K,) s, positions (K,3), joined (K-1,) bool or
        None). The steered pass knows it (the camera's keys); live mode, which does not,
        takes the camera on as it moves now for LIVE_REST_LOOKAHEAD_S (``camera``: the
        CameraModel now, of the camera object ``shown``), None while it holds still or just
        cut to another camera."""
        if self.live:
            lens = camera.matrix_world[:3, 3]
            last, self.last_lens = self.last_lens, (frame, shown, lens)
            if last is None or last[0] != frame - 1 or last[1] != shown:
                return None
            velocity = (lens - last[2]) * self.fps
            if not velocity.any():
                return None
            ahead = LIVE_REST_LOOKAHEAD_S
            return np.array([0.0, ahead]), np.stack((lens, lens + velocity * ahead)), None
        if self.camera_path is None:
            return None
        frames, points = self.camera_path
        ahead = np.flatnonzero(frames >= frame - 1)
        joined = None if self.rest_joins is None else self.rest_joins[ahead[:-1]]
        return (frames[ahead] - (frame - 1)) * self.dt, points[ahead], joined

    def _free(self, frame):
        """(N,) the fragments predicted for the step into ``frame``: moving freely (their
        last step was a free one)."""
        return frame - 1 >= self.kinematic_ends

    def unavoided(self, failed):
        """core.shortfall summary of the ``failed`` (N,) fragments (still hit or cut open)."""
        s = self.step_settings
        cap_accel = shortfall.cap_acceleration(s.cap, s.cap_mode, self.masses)
        pushes = [self.pushes[frame] for frame in sorted(self.pushes)]
        return shortfall.unavoided(
            failed,
            needed=self.step.needed,
            cap_accel=shortfall.reach_acceleration(cap_accel, s.cap_policy),
            at_cap=shortfall.first_push_at_cap(
                np.stack(pushes) if pushes else np.zeros((0, len(failed), 3)), cap_accel
            ),
            unactuated=self.unactuated,
            inside_at_start=self.step.inside_at_start,
            push_off=s.k == 0 or s.cap == 0,
        )

    def _camera_now(self, frame):
        """The camera shown at ``frame`` (the state's): the shot's one, or in live mode with
        cuts the one the markers make active then (in ``frame_change_pre`` Blender has not
        switched ``scene.camera`` for the new frame yet, and a playback may differ)."""
        if not self.follows_cuts:
            return self.camera
        return active_camera_at(self.scene, frame)

    def effort(self):
        """(total added velocity in m/s, fragments touched)."""
        if not self.pushes:
            return 0.0, 0
        summary = metrics.effort(np.stack(list(self.pushes.values())) * self.dt)
        return summary["total_dv"], summary["touched"]
