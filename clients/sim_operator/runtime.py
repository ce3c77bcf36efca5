"""The simulated operator's body: a hand that streams its device and moves where a plan says.

Two things run side by side, as in a person:

- the **stream** (:meth:`OperatorRuntime.run`), a fixed-rate loop that samples the hand — its
  intended pose, plus physiological tremor — and sends it; it also remembers what the server
  showed, for the delayed view;
- the **intention** (a task plan coroutine) that calls :meth:`move_to`, :meth:`set_hand`,
  :meth:`engage` and waits on what it sees.

Steering works as for a person who has learned the mapping: while the clutch is held, the hand
goes where the *robot* should go (``TrackingAlignment`` inverts the server's mapping from the
anchor captured at engage), along a minimum-jerk path whose duration follows Fitts' law. After a
movement the operator watches the robot (with their reaction delay) and nudges the hand to
cancel the residual it shows — closed-loop on the observed end-effector pose, not on anything
the simulator knows.
"""

from __future__ import annotations

import asyncio
import logging
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from clients.session.client import SessionClient
from clients.sim_operator.alignment import TrackingAlignment
from clients.sim_operator.devices import OperatorDevice
from clients.sim_operator.errors import EpisodeRunError, SimOperatorError
from clients.sim_operator.min_jerk import MinJerkReach, fitts_duration
from clients.sim_operator.perception import DelayedView, SceneView, SeenPose
from clients.sim_operator.skill import SkillPreset
from clients.sim_operator.tremor import PhysiologicalTremor
from protocol.rotations import angle_between, axis_angle_to_matrix

log = logging.getLogger(__name__)

MAX_ANGULAR_SPEED = 1.0  # rad/s an operator turns a robot's wrist at
SETTLE_ANGLE_RAD = np.deg2rad(8.0)
BIAS_LIMIT_M = 0.015  # an operator nudges by centimetres, not decimetres
BIAS_CARRY_OVER = 0.5  # fraction of the learned correction kept for the next movement
RETURN_TO_NEUTRAL_S = 0.8


@dataclass(frozen=True)
class ClutchAnchor:
    """Device and end-effector poses at the moment the server engaged the clutch."""

    device_position: np.ndarray
    device_rotation: np.ndarray
    ee_position: np.ndarray
    ee_rotation: np.ndarray


@dataclass(frozen=True)
class MoveResult:
    settled: bool
    """Whether the robot was seen within tolerance before the operator moved on."""
    error_m: float
    """Distance between the goal and the end effector as last seen."""


class OperatorRuntime:
    """``rng`` draws the operator's decisions (aim, mistakes, pauses); ``tremor_rng`` (default:
    ``rng``) the tremor, so that decisions reproduce per seed whatever the stream timing."""

    def __init__(
        self,
        client: SessionClient,
        device: OperatorDevice,
        skill: SkillPreset,
        alignment: TrackingAlignment,
        rng: np.random.Generator,
        *,
        rate_hz: float = 30.0,
        clock: Callable[[], float] = time.monotonic,
        tremor_rng: np.random.Generator | None = None,
    ) -> None:
        if not 1.0 <= rate_hz <= 500.0:
            raise SimOperatorError(f"stream rate {rate_hz} Hz is outside 1-500 Hz")
        self.client = client
        self.device = device
        self.skill = skill
        self.alignment = alignment
        self.rng = rng
        self.rate_hz = rate_hz
        self.clock = clock
        self.view = DelayedView(skill.reaction_delay_s)
        self.tremor = PhysiologicalTremor(skill.tremor, tremor_rng or rng)
        self._neutral_position = np.array(device.neutral_position, dtype=np.float64)
        self._neutral_rotation = np.array(device.neutral_rotation, dtype=np.float64)
        self._device_position = self._neutral_position.copy()
        self._device_rotation = self._neutral_rotation.copy()
        self._free_move: tuple[MinJerkReach, float] | None = None  # device-space, unclutched
        self._anchor: ClutchAnchor | None = None
        self._reach: tuple[MinJerkReach, float] | None = None  # EE-space, clutched
        self._goal_position = np.zeros(3)
        self._goal_rotation = np.eye(3)
        self._bias = np.zeros(3)
        # Hand posture = (finger closure, thumb closure), both in [0, 1].
        self._hand_from = np.zeros(2)
        self._hand_to = np.zeros(2)
        self._hand_start = 0.0
        self._hand_duration = 1e-6
        self._tick_waiters: list[asyncio.Future[None]] = []
        self._failure: BaseException | None = None
        self._suspended = False  # the server opened the clutch under us (a hold)
        self._watched: object = None
        self._last_engage_request = -1e9
        self._yielded = False  # control went to a policy: re-anchor at wherever it leaves the arm
        self.samples_sent = 0
        self.reanchors = 0

    # ------------------------------------------------------------------ the stream

    async def run(self) -> None:
        """Stream until cancelled. Waiters of :meth:`_next_tick` see any failure it hits."""
        period = 1.0 / self.rate_hz
        deadline = self.clock()
        try:
            while True:
                now = self.clock()
                self.view.record(self.client.state, now)
                await self._watch_clutch(now)
                position, rotation, (closure, thumb) = self._sample(now)
                if await self.device.send(self.client, position, rotation, float(closure),
                                          float(thumb)) is not None:
                    self.samples_sent += 1
                self._wake(None)
                deadline += period
                delay = deadline - self.clock()
                if delay < -period:
                    deadline = self.clock()  # fell behind (a busy machine): do not burst-send
                await asyncio.sleep(max(0.0, delay))
        except asyncio.CancelledError:
            self._wake(EpisodeRunError("the operator stream stopped"))
            raise
        except BaseException as exc:
            self._failure = exc
            self._wake(exc)
            raise

    async def _watch_clutch(self, now: float) -> None:
        """Notice when the server opened the clutch (a hold: stale input, a reconnect) and
        re-anchor when it engages again, as a person stops when the robot stops, then goes on.

        The server re-engages at the device pose it receives then; our hand is held still
        meanwhile, so anchoring at that pose and the robot's pose then keeps the mapping exact.
        """
        state = self.client.state
        if self._anchor is None or state is None or state is self._watched:
            return
        self._watched = state
        if self.view.episode is not None and state.episode != self.view.episode:
            return
        if not state.clutch:
            if not self._suspended:
                log.info("the server released the clutch at step %d (%s %s); holding still",
                         state.step, state.control.source, state.control.trigger)
                self._suspended = True
            if self.device.needs_engage_intent and now - self._last_engage_request > 1.0:
                self._last_engage_request = now
                await self.device.engage(self.client)
            return
        if self._suspended:
            ee = SeenPose.from_wire(state.ee_pose)
            self._anchor = ClutchAnchor(self._device_position.copy(),
                                        self._device_rotation.copy(), ee.position, ee.rotation)
            self._suspended = False
            self.reanchors += 1
            if self._yielded:
                # A policy moved the arm meanwhile: aim where it is now, not where we left it,
                # or the first sample would drag the arm back to our old goal.
                self._goal_position, self._goal_rotation = ee.position, ee.rotation
                self._bias = np.zeros(3)
                self._yielded = False
            elif self._reach is not None:
                # Restart the interrupted movement from where the robot stopped.
                reach, _ = self._reach
                duration = self.movement_time(
                    float(np.linalg.norm(reach.end_position - ee.position)),
                    angle_between(ee.rotation, reach.end_rotation), self.skill.settle_tolerance_m)
                self._reach = (MinJerkReach(ee.position, reach.end_position, ee.rotation,
                                            reach.end_rotation, duration), now)

    def _sample(self, now: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        if self._suspended:
            position, rotation = self._device_position, self._device_rotation
        elif self._anchor is not None and self.device.engaged:
            goal_position, goal_rotation = self._commanded_ee(now)
            position, rotation = self.alignment.device_pose_for(
                goal_position + self._bias, goal_rotation,
                ee_engage_position=self._anchor.ee_position,
                ee_engage_rotation=self._anchor.ee_rotation,
                device_engage_position=self._anchor.device_position,
                device_engage_rotation=self._anchor.device_rotation,
            )
        elif self._free_move is not None:
            reach, started = self._free_move
            position, rotation = reach.position(now - started), reach.rotation(now - started)
        else:
            position, rotation = self._device_position, self._device_rotation
        self._device_position, self._device_rotation = position, rotation
        shaken_position = position + self.tremor.translation(now)
        rotvec = self.tremor.rotation_vector(now)
        angle = float(np.linalg.norm(rotvec))
        shaken_rotation = axis_angle_to_matrix(rotvec, angle) @ rotation if angle > 0 else rotation
        return shaken_position, shaken_rotation, self._posture(now)

    def _commanded_ee(self, now: float) -> tuple[np.ndarray, np.ndarray]:
        if self._reach is None:
            return self._goal_position, self._goal_rotation
        reach, started = self._reach
        return reach.position(now - started), reach.rotation(now - started)

    def _posture(self, now: float) -> np.ndarray:
        fraction = min(1.0, max(0.0, (now - self._hand_start) / self._hand_duration))
        return self._hand_from + (self._hand_to - self._hand_from) * fraction

    def _wake(self, error: BaseException | None) -> None:
        waiters, self._tick_waiters = self._tick_waiters, []
        for waiter in waiters:
            if not waiter.done():
                if error is None:
                    waiter.set_result(None)
                else:
                    waiter.set_exception(error)

    async def tick(self) -> None:
        """Wait for the stream's next sample (one stream period)."""
        await self._next_tick()

    async def _next_tick(self) -> None:
        if self._failure is not None:
            raise EpisodeRunError(f"the operator stream failed: {self._failure}")
        waiter: asyncio.Future[None] = asyncio.get_running_loop().create_future()
        self._tick_waiters.append(waiter)
        await waiter

    # ------------------------------------------------------------------ what the operator sees

    def seen(self) -> SceneView:
        """The scene as the operator perceives it now (late by the reaction delay)."""
        return self.view.seen(self.clock())

    async def wait_for_state(self, timeout_s: float = 10.0) -> SceneView:
        """Wait until at least one state has been seen."""
        deadline = self.clock() + timeout_s
        while True:
            try:
                return self.view.latest()
            except SimOperatorError:
                if self.clock() > deadline:
                    raise EpisodeRunError(
                        f"no state from the server within {timeout_s} s") from None
                await self._next_tick()

    # ------------------------------------------------------------------ what the operator does

    async def wait(self, seconds: float) -> None:
        end = self.clock() + max(0.0, seconds)
        while self.clock() < end:
            await self._next_tick()

    async def hesitate(self) -> None:
        """A human pause between movements (reading the scene, deciding)."""
        low, high = self.skill.pause_s
        await self.wait(float(self.rng.uniform(low, high)))

    async def engage(self, timeout_s: float = 10.0) -> None:
        """Hold still, press the clutch, wait for the server to show it engaged, anchor there."""
        self._free_move = None
        self._reach = None
        await self.device.engage(self.client)
        deadline = self.clock() + timeout_s
        while True:
            await self._next_tick()
            state = self.client.state
            if state is not None and state.clutch:
                break
            if self.clock() > deadline:
                raise EpisodeRunError(f"the server did not engage the clutch within {timeout_s} s")
        # The robot stands still while the hand does: its pose now is the server's T_e,0.
        ee = self.view.latest().ee
        self._anchor = ClutchAnchor(self._device_position.copy(), self._device_rotation.copy(),
                                    ee.position, ee.rotation)
        self._goal_position, self._goal_rotation = ee.position, ee.rotation
        self._bias = np.zeros(3)

    async def release(self) -> None:
        """Let go of the clutch and bring the hand back to its comfortable pose."""
        if self.device.engaged:
            await self.device.release(self.client)
        self._anchor = None
        self._reach = None
        self._suspended = False
        start = self.clock()
        self._free_move = (MinJerkReach(
            self._device_position, self._neutral_position,
            self._device_rotation, self._neutral_rotation, RETURN_TO_NEUTRAL_S), start)
        await self.wait(RETURN_TO_NEUTRAL_S)

    def movement_time(self, distance: float, angle: float, tolerance: float) -> float:
        skill = self.skill
        fitts = fitts_duration(distance, 2.0 * tolerance, skill.fitts_a_s, skill.fitts_b_s)
        # A minimum-jerk reach peaks at 1.875x its mean speed; keep the peak under the cap.
        speed_bound = 1.875 * distance / skill.max_speed_mps
        turn_bound = 1.875 * angle / MAX_ANGULAR_SPEED
        return max(fitts, speed_bound, turn_bound, 0.2)

    async def move_to(
        self,
        position: np.ndarray,
        rotation: np.ndarray | None = None,
        *,
        tolerance: float | None = None,
        settle: bool = True,
    ) -> MoveResult:
        """Move the robot's end effector to ``position`` (and ``rotation``), base frame.

        Returns once the operator, watching, sees it there (or gives up correcting).
        """
        if self._anchor is None:
            raise SimOperatorError("move_to needs the clutch engaged (call engage first)")
        target_position = np.asarray(position, dtype=np.float64)
        target_rotation = self._goal_rotation if rotation is None else np.asarray(rotation)
        tol = self.skill.settle_tolerance_m if tolerance is None else tolerance
        now = self.clock()
        start_position, start_rotation = self._commanded_ee(now)
        distance = float(np.linalg.norm(target_position - start_position))
        angle = angle_between(start_rotation, target_rotation)
        duration = self.movement_time(distance, angle, tol)
        self._bias = self._bias * BIAS_CARRY_OVER
        self._reach = (MinJerkReach(start_position, target_position, start_rotation,
                                    target_rotation, duration), now)
        self._goal_position, self._goal_rotation = target_position, target_rotation
        while self._suspended or not self._reach_done():
            await self._next_tick()
        self._reach = None
        if not settle:
            return MoveResult(False, self._seen_error())
        return await self._settle(tol)

    @property
    def reach_remaining_s(self) -> float:
        """Seconds left of the reach :meth:`move_to` is making (0 when it is not reaching)."""
        if self._reach is None:
            return 0.0
        reach, started = self._reach
        return max(0.0, reach.duration - (self.clock() - started))

    def _reach_done(self) -> bool:
        if self._reach is None:
            return True
        reach, started = self._reach
        return reach.done(self.clock() - started)

    async def _settle(self, tolerance: float) -> MoveResult:
        """Watch the robot and nudge the hand until the robot is seen at the goal."""
        deadline = self.clock() + self.skill.settle_timeout_s
        dt = 1.0 / self.rate_hz
        while True:
            if self._suspended:
                deadline += 1.0 / self.rate_hz  # waiting for the robot is not correcting
                await self._next_tick()
                continue
            seen = self.seen().ee
            error = self._goal_position - seen.position
            distance = float(np.linalg.norm(error))
            turned = angle_between(seen.rotation, self._goal_rotation)
            if distance <= tolerance and turned <= SETTLE_ANGLE_RAD:
                return MoveResult(True, distance)
            if self.clock() > deadline:
                log.debug("gave up settling: %.1f mm, %.1f deg off", distance * 1e3,
                          np.rad2deg(turned))
                return MoveResult(False, distance)
            self._bias = np.clip(self._bias + self.skill.correction_gain * dt * error,
                                 -BIAS_LIMIT_M, BIAS_LIMIT_M)
            await self._next_tick()

    def _seen_error(self) -> float:
        return float(np.linalg.norm(self._goal_position - self.seen().ee.position))

    async def set_hand(self, closure: float, thumb: float | None = None,
                       duration_s: float | None = None, *, wait: bool = True) -> None:
        """Open (0) or close (1) the hand over ``duration_s`` (default: the skill's);
        ``thumb`` moves the thumb on its own (``None``: with the fingers). ``wait=False``
        starts the movement and returns at once: the hand goes on closing while the arm moves."""
        now = self.clock()
        target = np.clip([closure, closure if thumb is None else thumb], 0.0, 1.0)
        current = self._posture(now)
        full = self.skill.hand_close_s if duration_s is None else duration_s
        duration = max(1e-3, full * float(np.abs(target - current).max()))
        self._hand_from, self._hand_to = current, target
        self._hand_start, self._hand_duration = now, duration
        if wait:
            await self.wait(duration)

    @property
    def closure(self) -> float:
        return float(self._posture(self.clock())[0])

    @property
    def goal(self) -> tuple[np.ndarray, np.ndarray]:
        """The end-effector pose the operator is currently aiming for."""
        return self._goal_position.copy(), self._goal_rotation.copy()

    def reseed(self, seed: int) -> None:
        """Draw the operator's decisions (aim, mistakes, pauses) from ``seed`` from now on."""
        self.rng = np.random.default_rng([seed, 0])

    def yield_to_policy(self) -> None:
        """Stop driving: a policy has the robot. The hand stays where it is (a moving hand would
        take control back by motion); when the server engages the clutch again the operator
        re-anchors at the robot's pose then and aims from there."""
        now = self.clock()
        self._goal_position, self._goal_rotation = self._commanded_ee(now)
        self._reach = None
        self._yielded = True

    async def resume_driving(self, timeout_s: float = 10.0) -> None:
        """After a policy had the robot: wait until the server follows our input again (clutch
        engaged, re-anchored), aiming from wherever the robot is now."""
        deadline = self.clock() + timeout_s
        while True:
            state = self.client.state
            if not self._suspended and state is not None and state.clutch:
                break
            if self.clock() > deadline:
                raise EpisodeRunError(f"the server did not hand the arm back within {timeout_s} s")
            await self._next_tick()
        if self._yielded:  # the policy gave up within a step: the clutch never visibly opened
            # The server re-engaged at the device pose and robot pose of that step; both stood
            # still since, so anchoring at them now is the server's anchor.
            ee = self.view.latest().ee
            self._anchor = ClutchAnchor(self._device_position.copy(),
                                        self._device_rotation.copy(), ee.position, ee.rotation)
            self._goal_position, self._goal_rotation = ee.position, ee.rotation
            self._bias = np.zeros(3)
            self._yielded = False

    async def rewind(self, seconds: float, timeout_s: float = 10.0) -> int:
        """Rewind the episode `seconds` back to record a correction again from there (the
        server ends it ``rewound`` and starts a linked branch in our hands): the new episode's
        index, once the server's state shows it, with the abandoned branch's scene and anchor
        forgotten. `EpisodeRunError` with the server's answer (the valid range) if refused."""
        state = self.client.state
        before = state.episode if state is not None else None
        seq = await self.client.rewind(seconds)
        deadline = self.clock() + timeout_s
        while True:
            refused = next((e for e in self.client.errors if e.ref_seq == seq), None)
            if refused is not None:
                raise EpisodeRunError(f"rewind refused ({refused.code}): {refused.message}")
            state = self.client.state
            if state is not None and state.episode is not None and state.episode != before:
                self.reset_episode(state.episode)
                return state.episode
            if self.clock() > deadline:
                raise EpisodeRunError(f"the server did not rewind within {timeout_s} s")
            await self._next_tick()

    def reset_episode(self, episode: int | None) -> None:
        """Forget the last episode's scene and anchor (the robot was reset); from now on see
        only states of ``episode``."""
        self.view.clear(episode)
        self._anchor = None
        self._reach = None
        self._suspended = False
        self._yielded = False
        self._bias = np.zeros(3)
