"""``WalkingMpcSystem``: a Stage-1 walking planner as a Drake LeafSystem.

A thin wrapper over a :class:`drake_handmpc.walking.planner.WalkingPlanner` it
receives (the LIPM MPC by default, built by :meth:`WalkingMpcSystem.from_config`):
a periodic unrestricted update every planner period replans from the measured
CoM state and stores the plan in abstract state; the output ports only read the
stored plan, through two cache entries that depend on that state alone.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, LeafSystem, ValueProducer

from drake_handmpc.core.config import GaitConfig, MpcConfig, RobotConfig
from drake_handmpc.core.errors import ConfigError
from drake_handmpc.core.lifetime import weak_method
from drake_handmpc.core.validation import require_finite_array
from drake_handmpc.walking.plan import (
    ComSegments,
    Footholds,
    FootstepPlan,
    NoStepHalfPlane,
    WalkingPlan,
)
from drake_handmpc.walking.planner import WalkingPlanner, make_walking_planner


@dataclass(frozen=True)
class _MpcMemory:
    """The system's abstract state: the stored plan, the landed footholds and the counts
    (``softened``: plans solved with the terminal constraint softened; ``first_softened_s``:
    the start time of the first of them, s, -1 before it)."""

    plan: WalkingPlan
    footholds: Footholds
    solves: int
    failures: int
    softened: int = 0
    first_softened_s: float = -1.0


class _FootstepMemo:
    """The footstep port's time-independent part per gait key ``(cycle, in_double_support)``.

    A pure function of the stored memory and the key, filled on first use (the
    port is read every 1 kHz tick; the key changes a few times per gait cycle).
    It lives in a cache entry that depends on the abstract state only, so a new
    plan starts an empty memo; it never changes a result.
    """

    __slots__ = ("plans",)

    def __init__(self):
        self.plans: dict = {}


class WalkingMpcSystem(LeafSystem):
    """Stage-1 planner (paper Sec. IV-A): replans every ``planner.period_s`` seconds.

    .. pydrake_system::

        name: WalkingMpcSystem
        input_ports:
        - com_state
        - reach_delay_steps
        - velocity_command (optional)
        - hand_out_of_reach (optional)
        output_ports:
        - com_desired
        - walking_plan
        - footstep_plan
        - zmp_slack

    Input ports:
        com_state: (6,) CoM position xyz (m) and velocity xyz (m/s) in world;
            only x and y are used (the LIPM height is ``robot.com_height_m``).
        reach_delay_steps: (1,) N_D, the steps the hand needs to reach a
            contact; rounded to an integer and clipped to [0, N] (N: no hand). A
            non-finite value makes that tick's solve count as failed.
        velocity_command: (2,) commanded CoM velocity xy in m/s; when not
            connected, ``reference_velocity_xy`` from the constructor.
        hand_out_of_reach: (1,) > 0.5 while the hand planner's out-of-reach latch is
            set (its output of that name); passed to the planner's ``solve`` (each plan
            records what it did with it); unconnected or not finite: 0.

    Output ports:
        com_desired: (9,) CoM position (m), velocity (m/s), acceleration (m/s^2)
            in world at the current time, from the stored plan's jerk model.
        walking_plan: the stored :class:`WalkingPlan`.
        footstep_plan: :class:`FootstepPlan` at the current time (stance foot,
            next footstep, liftoff and touchdown times, gait phase in [0, 1)).
        zmp_slack: (N, 2) ndarray, the plan's slack S (m). Delta Z = S.

    State: one abstract state (the plan, the landed footholds, counts of solves
    and failed solves). The acceleration of the planner's initial state comes
    from the stored plan (the plant measures position and velocity only).
    A footstep of the stored plan whose touchdown time has come is committed
    to the footholds before the solve at that time.

    Cache: the planner's per-context copy (its solver workspaces); the stored
    plan's :class:`ComSegments` (read by ``com_desired``); the footstep memo
    (read by ``footstep_plan``). The last two depend on the abstract state only.

    Args:
        planner: the Stage-1 planner (a :class:`WalkingPlanner`); the system
            solves with a per-context copy and only reads this one.
        reference_velocity_xy: (2,) default velocity command, m/s.
        initial_com_xy: (2,) CoM at t = 0 for the plan held before the first
            update, m; default the midpoint of the feet.
    """

    @classmethod
    def from_config(
        cls,
        robot: RobotConfig | None = None,
        gait: GaitConfig | None = None,
        mpc: MpcConfig | None = None,
        no_step_half_planes: tuple[NoStepHalfPlane, ...] | list[NoStepHalfPlane] = (),
        initial_footholds: Footholds | None = None,
        reference_velocity_xy=(0.0, 0.0),
        initial_com_xy=None,
        body_half_planes: tuple[NoStepHalfPlane, ...] | list[NoStepHalfPlane] = (),
    ) -> WalkingMpcSystem:
        """The system around the planner ``mpc`` selects (default the LIPM MPC).

        Args:
            robot, gait, mpc: configuration (validated by the planner); ``mpc`` is
                any registered planner config (``walking.planner.make_walking_planner``).
            no_step_half_planes: footstep centres p satisfy ``n . p >= d``.
            initial_footholds: the feet at t = 0 (m); default ``(0, +-w/2)``.
            reference_velocity_xy, initial_com_xy: as in the constructor.
            body_half_planes: CoM keep-out half-planes ``n . c >= d`` (m), planned
                by the LIPM MPC's capture mode.
        """
        planner = make_walking_planner(mpc, robot, gait, no_step_half_planes, initial_footholds,
                                       body_half_planes)
        return cls(planner, reference_velocity_xy=reference_velocity_xy,
                   initial_com_xy=initial_com_xy)

    def __init__(
        self,
        planner: WalkingPlanner,
        *,
        reference_velocity_xy=(0.0, 0.0),
        initial_com_xy=None,
    ):
        super().__init__()
        if not isinstance(planner, WalkingPlanner):
            raise ConfigError(f"planner={planner!r} does not implement WalkingPlanner "
                              "(use WalkingMpcSystem.from_config for a config)")
        self._planner = planner
        self._reference_velocity = require_finite_array(
            "reference_velocity_xy", reference_velocity_xy, (2,)
        ).copy()
        footholds = self._planner.initial_footholds()
        if initial_com_xy is None:
            initial_com_xy = 0.5 * (footholds.left_xy + footholds.right_xy)
        initial_com = require_finite_array("initial_com_xy", initial_com_xy, (2,))
        self._horizon = self._planner.horizon_steps
        self._schedule = self._planner.schedule
        period = self._planner.period_s
        initial_plan = self._planner.standing_plan(
            0.0, np.vstack([initial_com, np.zeros((2, 2))]), footholds, status="initial"
        )
        model_memory = _MpcMemory(plan=initial_plan, footholds=footholds, solves=0, failures=0)

        self._com_port = self.DeclareVectorInputPort("com_state", 6)
        self._delay_port = self.DeclareVectorInputPort("reach_delay_steps", 1)
        self._velocity_port = self.DeclareVectorInputPort("velocity_command", 2)
        self._out_of_reach_port = self.DeclareVectorInputPort("hand_out_of_reach", 1)
        self._memory_index = self.DeclareAbstractState(AbstractValue.Make(model_memory))
        # Per-context solver workspaces (a planner copy), never invalidated
        # (nothing_ticket): only the update uses them, and their contents only
        # warm-start the solver. self._planner itself is used read-only (gait clock,
        # plan shifting), so nothing on self changes after construction.
        self._scratch = self.DeclareCacheEntry(
            description="walking_mpc_solver",
            value_producer=ValueProducer(
                allocate=lambda: AbstractValue.Make(copy.deepcopy(self._planner)),
                calc=lambda context, value: None,
            ),
            prerequisites_of_calc={self.nothing_ticket()},
        )
        self.DeclarePeriodicUnrestrictedUpdateEvent(period, 0.0, self._update)
        state_ticket = self.abstract_state_ticket(self._memory_index)
        self._com_segments = self.DeclareCacheEntry(
            description="com_segments",
            value_producer=ValueProducer(
                allocate=lambda: AbstractValue.Make(ComSegments.of_plan(initial_plan)),
                calc=lambda context, value: value.set_value(
                    ComSegments.of_plan(self._memory(context).plan)),
            ),
            prerequisites_of_calc={state_ticket},
        )
        self._footstep_memo = self.DeclareCacheEntry(
            description="footstep_memo",
            value_producer=ValueProducer(
                allocate=lambda: AbstractValue.Make(_FootstepMemo()),
                calc=lambda context, value: value.set_value(_FootstepMemo()),
            ),
            prerequisites_of_calc={state_ticket},
        )
        self._com_desired_port = self.DeclareVectorOutputPort(
            "com_desired", BasicVector(9), weak_method(self._calc_com_desired),
            prerequisites_of_calc={self.time_ticket(), self._com_segments.ticket()},
        )
        self._plan_port = self.DeclareAbstractOutputPort(
            "walking_plan", lambda: AbstractValue.Make(initial_plan),
            weak_method(self._calc_plan),
            prerequisites_of_calc={state_ticket},
        )
        self._footstep_port = self.DeclareAbstractOutputPort(
            "footstep_plan",
            lambda: AbstractValue.Make(self._footstep_plan_at(0.0, model_memory)),
            weak_method(self._calc_footstep_plan),
            prerequisites_of_calc={self.time_ticket(), state_ticket,
                                   self._footstep_memo.ticket()},
        )
        self._slack_port = self.DeclareAbstractOutputPort(
            "zmp_slack", lambda: AbstractValue.Make(np.zeros((self._horizon, 2))),
            weak_method(self._calc_slack), prerequisites_of_calc={state_ticket},
        )

    # ------------------------------------------------------------------ access
    @property
    def planner(self) -> WalkingPlanner:
        """The planner, for read-only use (each context solves with its own copy); also
        read as ``mpc``, the name existing callers use."""
        return self._planner

    mpc = planner

    def get_com_state_input_port(self):
        return self._com_port

    def get_reach_delay_steps_input_port(self):
        return self._delay_port

    def get_hand_out_of_reach_input_port(self):
        return self._out_of_reach_port

    def get_velocity_command_input_port(self):
        return self._velocity_port

    def get_com_desired_output_port(self):
        return self._com_desired_port

    def get_walking_plan_output_port(self):
        return self._plan_port

    def get_footstep_plan_output_port(self):
        return self._footstep_port

    def get_zmp_slack_output_port(self):
        return self._slack_port

    def _memory(self, context) -> _MpcMemory:
        return context.get_abstract_state(self._memory_index).get_value()

    def failure_count(self, context) -> int:
        """Failed solves so far (each replaced by the previous plan shifted)."""
        return self._memory(context).failures

    def solve_count(self, context) -> int:
        """MPC updates so far."""
        return self._memory(context).solves

    def softened_count(self, context) -> int:
        """Plans so far that needed the softened retry (terminal constraint softened)."""
        return self._memory(context).softened

    def first_softened_time_s(self, context) -> float | None:
        """Start time of the first plan that needed the softened retry, s (None before)."""
        value = self._memory(context).first_softened_s
        return None if value < 0.0 else float(value)

    def current_plan(self, context) -> WalkingPlan:
        return self._memory(context).plan

    def current_footholds(self, context) -> Footholds:
        return self._memory(context).footholds

    # ------------------------------------------------------------------ update
    def _committed_footholds(self, memory: _MpcMemory, time_s: float) -> Footholds:
        """Footholds with every stored footstep whose touchdown is due by ``time_s``."""
        footholds = memory.footholds
        for step in memory.plan.footsteps:
            if step.touchdown_time_s <= time_s + 1e-9:
                footholds = footholds.with_foot(step.side, step.position_xy)
        return footholds

    def _update(self, context, state):
        time_s = context.get_time()
        memory = self._memory(context)
        footholds = self._committed_footholds(memory, time_s)
        com = self._com_port.Eval(context)
        delay_value = float(self._delay_port.Eval(context)[0])
        if self._velocity_port.HasValue(context):
            velocity = np.asarray(self._velocity_port.Eval(context), dtype=float)
        else:
            velocity = self._reference_velocity
        out_of_reach = False
        if self._out_of_reach_port.HasValue(context):
            flag = float(self._out_of_reach_port.Eval(context)[0])
            out_of_reach = math.isfinite(flag) and flag > 0.5
        # Run-time inputs never raise: anything non-finite is a counted failure
        # that keeps the previous plan (shifted), so no NaN reaches daqp or Drake.
        problem = None
        if not np.all(np.isfinite(com)):
            problem = f"non-finite com_state {np.asarray(com)!r}"
        elif not math.isfinite(delay_value):
            problem = f"non-finite reach_delay_steps {delay_value!r}"
        elif not np.all(np.isfinite(velocity)):
            problem = f"non-finite velocity_command {velocity!r}"
        on_grid_time = self._schedule.tick_of(time_s) * self._planner.period_s
        if problem is not None:
            plan = self._planner.shift_plan(memory.plan, footholds, status=f"fallback: {problem}")
        else:
            delay = int(np.clip(round(delay_value), 0, self._horizon))
            previous = memory.plan
            acceleration = previous.com_state_at(on_grid_time)[2, :2]
            com_state = np.vstack([com[0:2], com[3:5], acceleration])
            solver = self._scratch.get_mutable_cache_entry_value(context).GetMutableValueOrThrow()
            plan = solver.solve(
                on_grid_time, com_state, footholds, delay, velocity,
                previous_plan=None if previous.status == "initial" else previous,
                hand_out_of_reach=out_of_reach,
            )
        softened = plan.softened
        state.get_mutable_abstract_state(self._memory_index).set_value(
            _MpcMemory(
                plan=plan,
                footholds=footholds,
                solves=memory.solves + 1,
                failures=memory.failures + (1 if plan.failed else 0),
                softened=memory.softened + (1 if softened else 0),
                first_softened_s=(on_grid_time if softened and memory.first_softened_s < 0.0
                                  else memory.first_softened_s),
            )
        )

    # ----------------------------------------------------------------- outputs
    def _calc_com_desired(self, context, output):
        output.get_mutable_value()[:] = self._com_segments.Eval(context).state_flat(
            context.get_time())

    def _calc_plan(self, context, output):
        output.set_value(self._memory(context).plan)

    def _calc_slack(self, context, output):
        output.set_value(self._memory(context).plan.slack.copy())

    def _calc_footstep_plan(self, context, output):
        time_s = context.get_time()
        cycle, in_double_support, gait_phase = self._schedule.clock(time_s)
        memo = self._footstep_memo.Eval(context).plans
        plan = memo.get((cycle, in_double_support))
        if plan is None:
            plan = self._footstep_plan_at(time_s, self._memory(context))
            memo[(cycle, in_double_support)] = plan
        # The positional constructor, not dataclasses.replace: 2x cheaper at 1 kHz.
        output.set_value(FootstepPlan(
            time_s, plan.stance_side, plan.stance_position_xy, plan.swing_side,
            plan.swing_start_xy, plan.in_double_support, plan.next_footstep,
            plan.liftoff_time_s, plan.touchdown_time_s, gait_phase,
        ))

    def _footstep_plan_at(self, time_s: float, memory: _MpcMemory) -> FootstepPlan:
        gait = self._schedule.state(time_s)
        footholds = self._committed_footholds(memory, time_s)
        upcoming = [step for step in memory.plan.footsteps
                    if step.touchdown_time_s > time_s + 1e-9]
        next_footstep = upcoming[0] if upcoming else None
        return FootstepPlan(
            time_s=float(time_s),
            stance_side=gait["stance_side"],
            stance_position_xy=footholds.of(gait["stance_side"]).copy(),
            swing_side=gait["swing_side"],
            swing_start_xy=footholds.of(gait["swing_side"]).copy(),
            in_double_support=gait["in_double_support"],
            next_footstep=next_footstep,
            liftoff_time_s=gait["liftoff_time_s"],
            touchdown_time_s=gait["touchdown_time_s"],
            gait_phase=gait["gait_phase"],
        )


FOOTSTEP_VECTOR_SIZE = 8
"""Layout of ``footstep_vector``: [next_x, next_y, next_touchdown_s, next_is_left,
in_double_support, gait_phase, stance_x, stance_y]; NaN-free (zeros without a plan)."""


class FootstepPlanVector(LeafSystem):
    """The MPC's abstract ``footstep_plan`` flattened into a vector for logging.

    .. pydrake_system::

        name: FootstepPlanVector
        input_ports:
        - footstep_plan
        output_ports:
        - footstep_vector
    """

    def __init__(self, model_value: AbstractValue):
        super().__init__()
        self._plan_port = self.DeclareAbstractInputPort("footstep_plan", model_value)
        self._output = self.DeclareVectorOutputPort(
            "footstep_vector", FOOTSTEP_VECTOR_SIZE, self._calc,
            prerequisites_of_calc={self._plan_port.ticket()},
        )

    def get_footstep_plan_input_port(self):
        return self._plan_port

    def get_footstep_vector_output_port(self):
        return self._output

    def _calc(self, context, output):
        plan = self._plan_port.Eval(context)
        values = np.zeros(FOOTSTEP_VECTOR_SIZE)
        if plan is not None:
            step = plan.next_footstep
            if step is not None:
                values[0:2] = step.position_xy
                values[2] = step.touchdown_time_s
                values[3] = 1.0 if step.side == "left" else 0.0
            values[4] = 1.0 if plan.in_double_support else 0.0
            values[5] = plan.gait_phase
            values[6:8] = plan.stance_position_xy
        output.SetFromVector(np.where(np.isfinite(values), values, 0.0))
