"""``HandContactPlannerSystem``: the paper's Algorithm 1 as a mode machine in abstract state.

Each tick (a periodic unrestricted update every ``period_s``):

1. Filter the candidates reachable from the measured shoulder point
   (``contact_planner.arm_length``) and turn each one's time to reach
   (``distance / hand_speed + reach_delay`` from the hand's current point, the
   overhead the final approach still ahead) into N_D MPC steps; N_D goes to the
   walking MPC, which keeps its slack at zero for those first steps.
2. IDLE (or RELEASING) and max |Delta Z| over the horizon exceeds
   ``slack_trigger_threshold`` (m), Delta Z being the Stage-1 slack S of the
   stored walking plan (``trigger: slack``) or the shift the DCM error asks for
   (``trigger: dcm``, :meth:`HandContactPlannerSystem.trigger_shift`): run the
   contact MIQP (:func:`~drake_handmpc.contact_planner.plan_contact`) on that
   Delta Z. A choice moves to REACHING; no feasible candidate stays IDLE and
   records the reason. With no candidate reachable, or the planner disabled,
   N_D = N: the MPC plans pure stepping, S = 0 everywhere.
3. REACHING: the hand target is the chosen point. With ``replanning: switch``
   the MIQP is re-solved on every new walking plan until contact and the
   choice moves only by the switching rule (cheaper by ``switch_margin`` and
   the hand farther than ``switch_lock_distance_m`` from the current target);
   ``commit`` holds the first choice. Contact sensed (``hand_contact`` input)
   moves to IN_CONTACT.
4. IN_CONTACT: every tick, the single-candidate QP
   (:func:`~drake_handmpc.contact_force.solve_contact_force`) on the measured
   CoM and the walking plan's slack and CoM acceleration at the current time
   gives the desired hand force. When the whole planned slack trajectory has
   stayed below ``release_threshold`` for ``release_hold_s`` the hand releases
   (RELEASING: zero force, the hand target is the rest point) and returns to
   IDLE after ``release_time_s``.

Sign convention: the force is the force ON the robot, world frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, LeafSystem

from drake_handmpc.contact_force import solve_contact_force
from drake_handmpc.contact_planner import ContactPlannerConfig, plan_contact
from drake_handmpc.core.config import RobotConfig
from drake_handmpc.core.contacts import (
    ContactCandidate,
    reach_steps,
    reachable_mask,
    stack_candidates,
    time_to_reach,
    validated_candidates,
)
from drake_handmpc.core.errors import ConfigError
from drake_handmpc.core.validation import (
    require_finite_array,
    require_nonnegative,
    require_positive,
    require_positive_int,
)
from drake_handmpc.hand.command import HandCommand, HandMode
from drake_handmpc.walking.capture_shift import capture_point_error, capture_shift_gain
from drake_handmpc.walking.plan import WalkingPlan


@dataclass(frozen=True)
class PlannerState:
    """The planner's abstract state (also the ``planner_status`` output).

    Attributes:
        mode: the current :class:`HandMode`.
        chosen_index: candidate index, or -1 when none is chosen.
        mode_since_s: time the current mode was entered, s.
        hand_target: (3,) hand target point in world, m (the rest point when free).
        hand_force_desired: (3,) force ON the robot at the hand, world, N.
        reach_delay_steps: N_D sent to the walking MPC.
        miqp_solves: number of MIQP runs. miqp_time_s: wall time of the last one, s.
        force_solves: number of single-candidate QP runs in contact.
        force_infeasible: how many of those had no force inside the cone.
        force_full_cone: how many of those had no force inside the friction margin's
            cone and were solved again in the candidate's full cone (a fallback).
        last_reason: why the last MIQP chose nothing ("" otherwise).
        last_status: the last MIQP/QP status text.
        max_slack_before_contact_m: max |S| over the walking plans this system
            read until the first sensed contact (the whole run without one), m.
        first_contact_s: time of the first sensed contact, s (-1 before it).
        switches: candidate switches while reaching (``replanning: switch``).
        switches_locked: cheaper candidates not taken because the hand was within
            ``switch_lock_distance_m`` of its target.
        replanned_plan_time_s: start time of the walking plan last re-planned on, s.
        release_pending_since_s: in contact, since when the plan's slack has stayed
            below the release threshold, s (-1 while it is not).
        last_in_reach_s: the last tick at which a candidate was within the arm's reach
            of the shoulder, s (-inf before the first).
        out_of_reach: the out-of-reach latch: set once no candidate has been within reach
            for ``contact_planner.out_of_reach_after_s``, cleared once one has been within
            reach for as long without a break while the hand is idle (so it can be set
            while a candidate is within reach, or while the hand reaches); False while
            disabled.
    """

    mode: HandMode
    chosen_index: int
    mode_since_s: float
    hand_target: np.ndarray
    hand_force_desired: np.ndarray
    reach_delay_steps: int
    miqp_solves: int = 0
    miqp_time_s: float = 0.0
    force_solves: int = 0
    force_infeasible: int = 0
    force_full_cone: int = 0
    last_reason: str = ""
    last_status: str = ""
    max_slack_before_contact_m: float = 0.0
    first_contact_s: float = -1.0
    switches: int = 0
    switches_locked: int = 0
    replanned_plan_time_s: float = -1.0
    release_pending_since_s: float = -1.0
    last_in_reach_s: float = -math.inf
    in_reach_since_s: float = math.inf
    out_of_reach: bool = False


class HandContactPlannerSystem(LeafSystem):
    """Stage 2 of the paper: when and where the hand touches, and with what force.

    .. pydrake_system::

        name: HandContactPlannerSystem
        input_ports:
        - walking_plan
        - com_state
        - hand_position
        - shoulder_position
        - hand_contact
        output_ports:
        - hand_command
        - reach_delay_steps
        - hand_out_of_reach
        - planner_status

    Input ports:
        walking_plan: the Stage-1 :class:`WalkingPlan` (slack S = Delta Z, CoM plan).
        com_state: (6,) measured CoM position (m) and velocity (m/s), world.
        hand_position: (3,) measured hand contact point, world, m.
        shoulder_position: (3,) measured shoulder point, world, m.
        hand_contact: (1,) > 0.5 while contact with the chosen surface is sensed.

    Output ports (all read the stored state only):
        hand_command: the :class:`~drake_handmpc.hand.command.HandCommand` (mode,
            target m world, the chosen candidate or None, desired force N world on
            the robot), unpacked into vectors by
            :class:`~drake_handmpc.hand.command_vectors.HandCommandVectors`.
        reach_delay_steps: (1,) N_D for the walking MPC.
        hand_out_of_reach: (1,) 1 while the out-of-reach latch is set
            (``PlannerState.out_of_reach``), for the walking MPC's input of that name
            (``mpc.out_of_reach_polygon_scale``); 0 otherwise and while disabled.
        planner_status: the :class:`PlannerState`.

    Args:
        candidates: the wall's :class:`ContactCandidate` list (may be empty).
        config: :class:`ContactPlannerConfig` (validated here).
        robot: :class:`RobotConfig` (mass).
        mpc_period_s: the walking MPC step T, s (N_D is counted in these).
        horizon_steps: the walking MPC horizon N (N_D is clipped to N - 1).
        period_s: this system's tick, s.
        rest_offset_W: (3,) hand rest point relative to the shoulder, world, m.
        release_time_s: how long RELEASING lasts before IDLE, s.
        release_hold_s: in contact, how long max |S| must stay below
            ``release_threshold`` before the hand lets go, s (0: at once).
        enabled: False makes the planner inert (``--no-hand``): always IDLE,
            N_D = N (no slack anywhere in the plan: pure stepping), zero force.
            With no candidate reachable N_D is N as well.
    """

    def __init__(
        self,
        candidates,
        config: ContactPlannerConfig | None = None,
        robot: RobotConfig | None = None,
        *,
        mpc_period_s: float = 0.1,
        horizon_steps: int = 16,
        period_s: float = 0.01,
        rest_offset_W=(0.0, 0.0, -0.55),
        release_time_s: float = 0.3,
        release_hold_s: float = 0.0,
        enabled: bool = True,
    ):
        super().__init__()
        self._candidates = validated_candidates(candidates, require_names=True)
        self._arrays = stack_candidates(self._candidates) if self._candidates else None
        self._config = (config or ContactPlannerConfig()).validate()
        self._robot = (robot or RobotConfig()).validate()
        self._mpc_period = require_positive("mpc_period_s", mpc_period_s)
        self._horizon = require_positive_int("horizon_steps", horizon_steps)
        if self._horizon < 2:
            raise ConfigError(f"horizon_steps={horizon_steps!r} must be >= 2")
        self._period = require_positive("period_s", period_s)
        self._rest_offset = require_finite_array("rest_offset_W", rest_offset_W, (3,)).copy()
        self._release_time = require_nonnegative("release_time_s", release_time_s)
        self._release_hold = require_nonnegative("release_hold_s", release_hold_s)
        self._enabled = bool(enabled)
        # The in-contact force QP's settings (ContactPlannerConfig.contact_*).
        self._friction_margin = self._config.contact_friction_margin
        self._contact_com = self._config.contact_com
        self._contact_point = self._config.contact_point
        self._max_delay = self._horizon - 1
        # The DCM trigger's G per N_D (a pure function of the MPC's discrete model).
        self._capture_gains = np.array([
            capture_shift_gain(self._mpc_period, self._horizon, self._robot.com_height_m, d)
            for d in range(self._horizon)])
        # N_D = N: no sample of the horizon may use slack (no hand to provide it).
        self._no_hand_delay = self._horizon

        initial = PlannerState(
            mode=HandMode.IDLE, chosen_index=-1, mode_since_s=0.0,
            hand_target=np.zeros(3), hand_force_desired=np.zeros(3),
            reach_delay_steps=self._no_hand_delay,
        )
        self._plan_port = self.DeclareAbstractInputPort(
            "walking_plan", AbstractValue.Make(_placeholder_plan()))
        self._com_port = self.DeclareVectorInputPort("com_state", 6)
        self._hand_port = self.DeclareVectorInputPort("hand_position", 3)
        self._shoulder_port = self.DeclareVectorInputPort("shoulder_position", 3)
        self._contact_port = self.DeclareVectorInputPort("hand_contact", 1)
        self._state_index = self.DeclareAbstractState(AbstractValue.Make(initial))
        self.DeclarePeriodicUnrestrictedUpdateEvent(self._period, 0.0, self._update)
        # A forced update runs the same tick on demand (tests, single-step tools).
        self.DeclareForcedUnrestrictedUpdateEvent(self._update)
        ticket = {self.abstract_state_ticket(self._state_index)}
        self._command_port = self.DeclareAbstractOutputPort(
            "hand_command", lambda: AbstractValue.Make(HandCommand.idle()),
            lambda c, o: o.set_value(self.hand_command(c)), prerequisites_of_calc=ticket)
        self._delay_port = self.DeclareVectorOutputPort(
            "reach_delay_steps", BasicVector(1),
            lambda c, o: o.SetAtIndex(0, float(self._state(c).reach_delay_steps)),
            prerequisites_of_calc=ticket)
        self._out_of_reach_port = self.DeclareVectorOutputPort(
            "hand_out_of_reach", BasicVector(1),
            lambda c, o: o.SetAtIndex(0, 1.0 if self._state(c).out_of_reach else 0.0),
            prerequisites_of_calc=ticket)
        self._status_port = self.DeclareAbstractOutputPort(
            "planner_status", lambda: AbstractValue.Make(initial),
            lambda c, o: o.set_value(self._state(c)), prerequisites_of_calc=ticket)

    # ------------------------------------------------------------------ access
    @property
    def candidates(self) -> tuple[ContactCandidate, ...]:
        return self._candidates

    def get_walking_plan_input_port(self):
        return self._plan_port

    def get_com_state_input_port(self):
        return self._com_port

    def get_hand_position_input_port(self):
        return self._hand_port

    def get_shoulder_position_input_port(self):
        return self._shoulder_port

    def get_hand_contact_input_port(self):
        return self._contact_port

    def get_hand_command_output_port(self):
        return self._command_port

    def get_reach_delay_steps_output_port(self):
        return self._delay_port

    def get_hand_out_of_reach_output_port(self):
        return self._out_of_reach_port

    def get_planner_status_output_port(self):
        return self._status_port

    def planner_state(self, context) -> PlannerState:
        """The stored :class:`PlannerState`."""
        return self._state(context)

    def hand_command(self, context) -> HandCommand:
        """The :class:`HandCommand` of the stored state (what ``hand_command`` carries)."""
        s = self._state(context)
        index = int(s.chosen_index)
        candidate = self._candidates[index] if 0 <= index < len(self._candidates) else None
        return HandCommand(
            mode=HandMode(s.mode), target_W=np.array(s.hand_target, dtype=float),
            candidate=candidate, force_desired_W=np.array(s.hand_force_desired, dtype=float),
            candidate_index=index if candidate is not None else -1)

    def _state(self, context) -> PlannerState:
        return context.get_abstract_state(self._state_index).get_value()

    # ------------------------------------------------------------------ update
    def _update(self, context, state):
        previous = self._state(context)
        time_s = context.get_time()
        shoulder = self._shoulder_port.Eval(context)
        hand = self._hand_port.Eval(context)
        rest = np.asarray(shoulder) + self._rest_offset
        plan: WalkingPlan = self._plan_port.Eval(context)
        slack_max = float(np.max(np.abs(plan.slack))) if plan.slack.size else 0.0
        contact = float(self._contact_port.Eval(context)[0]) > 0.5
        if previous.first_contact_s < 0.0:
            previous = replace(previous, max_slack_before_contact_m=max(
                previous.max_slack_before_contact_m, slack_max if np.isfinite(slack_max)
                else previous.max_slack_before_contact_m))
            if contact:
                previous = replace(previous, first_contact_s=float(time_s))
        if (not self._enabled or self._arrays is None
                or not (np.all(np.isfinite(shoulder)) and np.all(np.isfinite(hand)))):
            new = replace(previous, mode=HandMode.IDLE, chosen_index=-1,
                          hand_target=_finite_or_zero(rest), hand_force_desired=np.zeros(3),
                          reach_delay_steps=self._no_hand_delay, out_of_reach=False)
            state.get_mutable_abstract_state(self._state_index).set_value(new)
            return
        reachable = reachable_mask(self._arrays, shoulder, self._config.arm_length)
        # The overhead is still ahead at every tick of a reach: it is the slow final
        # approach (the humanoid's guard), not a start-up delay.
        steps = np.minimum(
            reach_steps(time_to_reach(self._arrays, hand, self._config.hand_speed,
                                      self._config.reach_delay), self._mpc_period),
            self._max_delay)
        new = self._step(previous, time_s, plan, slack_max, reachable, steps, contact, rest,
                         context, np.asarray(hand, dtype=float))
        new = self._with_out_of_reach(previous, new, float(time_s), bool(np.any(reachable)))
        state.get_mutable_abstract_state(self._state_index).set_value(new)

    def _with_out_of_reach(self, previous: PlannerState, new: PlannerState, t: float,
                           in_reach: bool) -> PlannerState:
        """``new`` with the out-of-reach latch of this tick: set once no candidate has been
        within reach for ``out_of_reach_after_s``; cleared once one has been within reach
        for as long without a break while the hand is free."""
        hold = self._config.out_of_reach_after_s - 1e-9
        last = t if in_reach else previous.last_in_reach_s
        since = (min(previous.in_reach_since_s, t) if in_reach else math.inf)
        latched = previous.out_of_reach
        if not latched and t - last >= hold:
            latched = True
        elif latched and t - since >= hold and new.mode == HandMode.IDLE:
            latched = False
        return replace(new, last_in_reach_s=last, in_reach_since_s=since,
                       out_of_reach=latched)

    def _step(self, s: PlannerState, t, plan, slack_max, reachable, steps, contact, rest,
              context, hand) -> PlannerState:
        config = self._config
        mode = s.mode
        if mode == HandMode.RELEASING and t - s.mode_since_s >= self._release_time:
            s = replace(s, mode=HandMode.IDLE, chosen_index=-1, mode_since_s=t)
            mode = HandMode.IDLE
        if mode in (HandMode.IDLE, HandMode.RELEASING):
            fastest = (int(np.min(steps[reachable])) if np.any(reachable)
                       else self._no_hand_delay)
            # The slack trigger reads the plan's slack, so the MPC plans with the fastest
            # reach; the DCM trigger reads a pure-stepping plan (N_D = N).
            delay = fastest if config.trigger == "slack" else self._no_hand_delay
            target = rest if mode == HandMode.IDLE else s.hand_target
            s = replace(s, hand_target=target, hand_force_desired=np.zeros(3),
                        reach_delay_steps=delay)
            if not np.any(reachable):
                return s
            delta = self.trigger_shift(plan, fastest)
            if float(np.max(np.abs(delta))) > config.slack_trigger_threshold:
                return self._choose(s, t, plan, delta, reachable, steps)
            return s
        index = s.chosen_index
        candidate = self._candidates[index]
        if mode == HandMode.REACHING:
            if contact:
                s = replace(s, mode=HandMode.IN_CONTACT, mode_since_s=t)
                return self._contact_force(s, t, plan, candidate, context)
            if (slack_max < config.release_threshold
                    and plan.start_time_s > s.mode_since_s + 1e-9):
                # The need vanished before contact (in a plan made after the reach began,
                # with its N_D; the DCM trigger's plan had none): abandon the reach.
                return replace(s, mode=HandMode.IDLE, chosen_index=-1, mode_since_s=t,
                               hand_target=rest, reach_delay_steps=self._no_hand_delay)
            s = replace(s, hand_target=candidate.position.copy(),
                        hand_force_desired=np.zeros(3), reach_delay_steps=int(steps[index]))
            if (config.replanning == "switch"
                    and abs(plan.start_time_s - s.replanned_plan_time_s) > 1e-9):
                s = self._replan(s, plan, reachable, steps, hand)
            return s
        # IN_CONTACT: let go once the need has stayed below the release threshold for
        # release_hold_s (a need that comes back within it keeps the same contact).
        if slack_max < config.release_threshold:
            since = s.release_pending_since_s if s.release_pending_since_s >= 0.0 else t
            if t - since >= self._release_hold - 1e-9:
                return replace(s, mode=HandMode.RELEASING, mode_since_s=t, hand_target=rest,
                               hand_force_desired=np.zeros(3),
                               reach_delay_steps=self._max_delay,
                               release_pending_since_s=-1.0)
            s = replace(s, release_pending_since_s=float(since))
        elif s.release_pending_since_s >= 0.0:
            s = replace(s, release_pending_since_s=-1.0)
        if not contact:
            # Contact lost: reach for the same point again.
            return replace(s, mode=HandMode.REACHING, mode_since_s=t,
                           hand_force_desired=np.zeros(3), reach_delay_steps=int(steps[index]),
                           release_pending_since_s=-1.0)
        return self._contact_force(s, t, plan, candidate, context)

    def trigger_shift(self, plan: WalkingPlan, fastest: int) -> np.ndarray:
        """(N, 2) the Delta Z trajectory the trigger reads, m (``contact_planner.trigger``).

        ``slack``: the plan's slack. ``dcm``: zero before step ``fastest`` (the
        fastest reach), then the smallest constant shift that makes the
        pure-stepping plan's state capturable,
        :func:`~drake_handmpc.walking.minimal_capture_shift` from the plan the
        MPC already made: ``-e / G``, e the plan's horizon-end capture-point
        error outside its virtual footstep's box (else the last sample's support
        box), G = 1 + d xi_N / d S of the MPC's discrete model
        (:func:`~drake_handmpc.walking.capture_shift.capture_shift_gain`, built
        once per N_D). This is the shift the capture mode's MPC asks for while
        its CoM keep-out rows are inactive.
        """
        if self._config.trigger == "slack":
            return plan.slack
        N = plan.horizon_steps
        delta = np.zeros((N, 2))
        if fastest >= N:
            return delta
        gain = (self._capture_gains[fastest] if N == self._horizon else
                capture_shift_gain(plan.period_s, N, self._robot.com_height_m, fastest))
        delta[fastest:] = -capture_point_error(plan) / gain
        return delta if np.all(np.isfinite(delta)) else np.zeros((N, 2))

    def _miqp(self, plan: WalkingPlan, delta, reachable, steps, solve_leaves=()):
        config = self._config
        return plan_contact(
            self._arrays, delta, plan.com_position, plan.com_acceleration[:, :2],
            mass=self._robot.mass_kg, kappa=config.kappa, formulation=config.formulation,
            method=config.method, zmp_slack_bound=config.zmp_slack_bound,
            reachable=reachable, reach_steps=steps,
            max_branch_and_bound_nodes=config.max_branch_and_bound_nodes,
            solve_leaves=solve_leaves,
        )

    def _choose(self, s: PlannerState, t, plan: WalkingPlan, delta, reachable,
                steps) -> PlannerState:
        try:
            result = self._miqp(plan, delta, reachable, steps)
        except ConfigError as error:
            # A malformed plan (e.g. non-finite numbers from a failed upstream solve) must
            # not end the simulation: no choice this tick, and the reason is recorded.
            return replace(s, miqp_solves=s.miqp_solves + 1, last_status="invalid_plan",
                           last_reason=str(error))
        s = replace(s, miqp_solves=s.miqp_solves + 1, miqp_time_s=result.solve_time_s,
                    last_status=result.status, last_reason=result.reason,
                    replanned_plan_time_s=float(plan.start_time_s))
        if result.index is None:
            return s
        index = int(result.index)
        return replace(s, mode=HandMode.REACHING, chosen_index=index, mode_since_s=t,
                       hand_target=self._candidates[index].position.copy(),
                       hand_force_desired=np.zeros(3), reach_delay_steps=int(steps[index]))

    def _replan(self, s: PlannerState, plan: WalkingPlan, reachable, steps,
                hand) -> PlannerState:
        """Algorithm 1 while reaching: the MIQP on the new plan, and the switching rule.

        Switch to the new choice only if its cost is below ``(1 - switch_margin)``
        times the current candidate's cost on the same plan (an infeasible current
        candidate costs inf) and the hand is farther than ``switch_lock_distance_m``
        from the current target. A failed solve keeps the choice.
        """
        config = self._config
        s = replace(s, replanned_plan_time_s=float(plan.start_time_s))
        try:
            # The current candidate's leaf is solved whatever its bound: the rule needs
            # its cost (the branch-and-bound would otherwise prune it, nan).
            result = self._miqp(plan, plan.slack, reachable, steps,
                                solve_leaves=(s.chosen_index,))
        except ConfigError as error:
            return replace(s, miqp_solves=s.miqp_solves + 1, last_status="invalid_plan",
                           last_reason=str(error))
        s = replace(s, miqp_solves=s.miqp_solves + 1, miqp_time_s=result.solve_time_s,
                    last_status=result.status, last_reason=result.reason)
        current = s.chosen_index
        if result.index is None or int(result.index) == current:
            return s
        current_cost = float(np.asarray(result.candidate_costs, dtype=float)[current])
        if not float(result.cost) < (1.0 - config.switch_margin) * current_cost:
            return s  # not cheaper by the margin (nan: the back end did not cost it)
        target = self._candidates[current].position
        if (np.all(np.isfinite(hand))
                and float(np.linalg.norm(hand - target)) <= config.switch_lock_distance_m):
            return replace(s, switches_locked=s.switches_locked + 1)
        index = int(result.index)
        return replace(s, chosen_index=index, hand_target=self._candidates[index].position.copy(),
                       reach_delay_steps=int(steps[index]), switches=s.switches + 1)

    def _contact_force(self, s: PlannerState, t, plan: WalkingPlan, candidate,
                       context) -> PlannerState:
        """The single-candidate QP at the current time (its CoM and contact point as
        configured), with the friction margin."""
        com = np.asarray(self._com_port.Eval(context))[:3]
        k = int(np.clip(np.searchsorted(plan.sample_times_s, t - 1e-9), 0,
                        plan.horizon_steps - 1))
        delta = plan.slack[k:k + 1]
        cdd = plan.com_acceleration[k:k + 1, :2]
        if self._contact_com == "plan" or not np.all(np.isfinite(com)) or com[2] <= 0.0:
            com = plan.com_position[k]
        palm = (self._hand_port.Eval(context) if self._contact_point == "palm"
                else np.full(3, np.nan))
        full_cone = 0
        try:
            result = self._solve_force(candidate, palm, self._friction_margin, delta, com, cdd)
            if not result.feasible[0] and self._friction_margin < 1.0:
                # No force fits the margin's cone: the candidate's own cone, counted, rather
                # than no force at all.
                result = self._solve_force(candidate, palm, 1.0, delta, com, cdd)
                full_cone = 1
        except ConfigError as error:
            # Same policy as the MIQP: a malformed plan gives zero force, counted.
            return replace(
                s, hand_target=candidate.position.copy(), hand_force_desired=np.zeros(3),
                reach_delay_steps=0, force_solves=s.force_solves + 1,
                force_infeasible=s.force_infeasible + 1, last_status="invalid_plan",
                last_reason=str(error))
        force = result.forces[0] if result.feasible[0] else np.zeros(3)
        if not np.all(np.isfinite(force)):
            force = np.zeros(3)
        return replace(
            s, hand_target=candidate.position.copy(), hand_force_desired=force,
            reach_delay_steps=0, force_solves=s.force_solves + 1,
            force_infeasible=s.force_infeasible + int(not result.feasible[0]),
            force_full_cone=s.force_full_cone + full_cone,
            last_status=result.solver_status[0],
        )

    def _solve_force(self, candidate, palm, friction_margin, delta, com, cdd):
        """The single-candidate QP on ``candidate`` with its mu scaled by ``friction_margin``."""
        return solve_contact_force(
            _contact_candidate(candidate, palm, friction_margin), delta, com[None, :], cdd,
            mass=self._robot.mass_kg, kappa=self._config.kappa,
            formulation=self._config.formulation, zmp_slack_bound=self._config.zmp_slack_bound,
        )


def _contact_candidate(candidate: ContactCandidate, palm, friction_margin: float):
    """The candidate moved to the measured palm's foot on its surface plane (where a
    sphere touching the plane touches it), its mu scaled by ``friction_margin``; the
    candidate itself when the palm is not finite, lies more than 5 cm off the plane, or
    nothing changes."""
    palm = np.asarray(palm, dtype=float)
    position = candidate.position
    if np.all(np.isfinite(palm)):
        n = candidate.normal
        foot = palm - float(n @ (palm - candidate.position)) * n
        if np.linalg.norm(foot - candidate.position) <= 0.05 and foot[2] > 0.0:
            position = foot
    if friction_margin == 1.0 and position is candidate.position:
        return candidate
    return ContactCandidate(position, candidate.rotation, candidate.mu * friction_margin,
                            candidate.max_normal_force, candidate.name)


def _finite_or_zero(vector) -> np.ndarray:
    vector = np.asarray(vector, dtype=float)
    return vector.copy() if np.all(np.isfinite(vector)) else np.zeros_like(vector)


def _placeholder_plan() -> WalkingPlan:
    """A zero-slack standing plan used only to type the abstract input port."""
    N = 1
    return WalkingPlan(
        start_time_s=0.0, period_s=0.1, sample_times_s=np.array([0.1]),
        initial_com_state=np.zeros((3, 3)), com_jerk_xy=np.zeros((N, 2)),
        com_position=np.array([[0.0, 0.0, 0.78]]), com_velocity=np.zeros((N, 3)),
        com_acceleration=np.zeros((N, 3)), zmp=np.zeros((N, 2)), slack=np.zeros((N, 2)),
        zmp_lower=np.zeros((N, 2)), zmp_upper=np.zeros((N, 2)),
        support_center_xy=np.zeros((N, 2)), footsteps=(), stance_side="left",
        stance_position_xy=np.zeros(2), other_foot_position_xy=np.zeros(2),
        in_double_support=True, gait_phase=0.0, reach_delay_steps=0, status="placeholder",
        solve_time_s=0.0,
    )
