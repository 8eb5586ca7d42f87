"""``LipmPlant``: the reduced-order robot, a point mass at constant height on two box feet.

The model (world frame, z up, SI units):

* State: CoM horizontal position c_xy (m) and velocity v_xy (m/s), continuous;
  the height is the constant ``robot.com_height_m``. Discrete state: the two
  footholds (m), which feet are on the ground, and a latched fall flag.
* Commanded ZMP: the robot "controller" tracks the MPC's ``com_desired`` with a
  PD law on the CoM, ``cdd_cmd = a_d + kp (c_d - c) + kd (v_d - v)``, and the
  centre of pressure the feet need for that acceleration is paper eq. 3 with the
  measured hand force (``lipm.zmp_hand``): a hand force shifts it by Delta Z.
  The push is a disturbance the controller does not know.
* The feet can only realize a centre of pressure inside the real (unscaled)
  support polygon: the stance foot box, or in double support the convex hull of
  both foot boxes. The needed one is projected onto that polygon; the resulting
  CoM acceleration follows from the Newton-Euler equations with the clamped
  centre of pressure Z, the hand force f at p and the push F at the CoM::

      m h cdd_xy = h F_xy + (c_xy - Z)(m g - f_z - F_z) + p_z f_xy - (p_xy - c_xy) f_z

  (with F = 0 and Z unclamped this is exactly eq. 3 solved for cdd).
* Footholds switch at touchdown: when the ``footstep_plan`` input says a foot is
  on the ground that was not, the foot is placed at the planned foothold and
  stays there until it lifts off.
* Fall criterion (latched, checked every ``update_period_s``), any of:

  1. *capture point*: the capture point ``xi = c + v / omega`` (omega =
     sqrt(g / h)) lies more than ``fall_capture_margin_m`` outside the region
     the LIPM ZMP ``c - h cdd / g`` can reach with the feet on the ground and
     the hand force applied now. From the Newton-Euler equation above (push
     left out: it is a transient, not a support), a foot CoP Z gives the LIPM
     ZMP ``A(Z) = (Z (m g - f_z) + p_xy f_z - p_z f_xy) / (m g)``, an affine map,
     so the region is the real support polygon mapped by A (the polygon itself
     when the hand carries nothing; shifted by -Delta Z when it does). A robot
     leaning on a wall through its hand is not fallen while the hand holds it;
     it is once the hand lets go (or slips off) and the feet cannot catch it;
  2. *body contact*: the CoM violates one of ``body_half_planes`` (``n . c >=
     d``): the trunk touches a wall (a wall face ``n . p = w`` and a body
     radius r give ``NoStepHalfPlane(n, w + r)``); the reduced model has no
     wall physics, so this is where it ends;
  3. the state became non-finite.

  The default margin 0.5 m: a walking robot's capture point runs ahead to the
  next foothold (0.2 m nominal, 0.4 m at the step limit) before touchdown, so a
  tighter margin would flag normal stepping; 0.5 m outside the reachable ZMP
  region means the CoM accelerates at >= omega^2 0.5 m = 6.3 m/s^2 away.
  ``fall_reason`` tells which criterion fired first (:data:`FALL_REASONS`).
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, LeafSystem, ValueProducer

from drake_handmpc.core.config import RobotConfig
from drake_handmpc.core.errors import ConfigError
from drake_handmpc.core.lifetime import weak_method
from drake_handmpc.core.lipm import GRAVITY
from drake_handmpc.core.validation import require_finite_array, require_positive
from drake_handmpc.walking.plan import FootstepPlan, validated_half_plane

FALL_REASONS = (None, "capture_point", "body_contact", "non_finite")
"""``fall_reason`` values by code: 0 not fallen (None), 1 capture point outside the
reachable ZMP region, 2 the CoM crossed a body half-plane, 3 non-finite state."""

# ----------------------------------------------------------------- geometry


def foot_corners(center_xy, length_m: float, width_m: float) -> np.ndarray:
    """(4, 2) corners of an axis-aligned foot box centred at ``center_xy`` (m)."""
    c = np.asarray(center_xy, dtype=float)
    hx, hy = 0.5 * length_m, 0.5 * width_m
    return c + np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]])


def convex_hull(points) -> np.ndarray:
    """(K, 2) counter-clockwise convex hull of (M, 2) points (monotone chain)."""
    pts = np.unique(np.asarray(points, dtype=float), axis=0)
    if len(pts) <= 2:
        return pts

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower, upper = [], []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 1e-15:
            lower.pop()
        lower.append(p)
    for p in pts[::-1]:
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 1e-15:
            upper.pop()
        upper.append(p)
    return np.array(lower[:-1] + upper[:-1])


def support_polygon(foot_centers, length_m: float, width_m: float) -> np.ndarray:
    """(K, 2) CCW convex hull of the boxes of the given foot centres (m)."""
    corners = np.vstack([foot_corners(c, length_m, width_m) for c in foot_centers])
    return convex_hull(corners)


def project_to_polygon(point_xy, polygon) -> np.ndarray:
    """The point of the convex CCW ``polygon`` (K, 2) nearest to ``point_xy`` (m)."""
    p = np.asarray(point_xy, dtype=float)
    vertices = np.asarray(polygon, dtype=float)
    edges = np.roll(vertices, -1, axis=0) - vertices
    relative = p - vertices
    if np.all(edges[:, 0] * relative[:, 1] - edges[:, 1] * relative[:, 0] >= 0.0):
        return p.copy()
    lengths = np.maximum(np.einsum("ij,ij->i", edges, edges), 1e-300)
    s = np.clip(np.einsum("ij,ij->i", relative, edges) / lengths, 0.0, 1.0)
    candidates = vertices + s[:, None] * edges
    distances = np.linalg.norm(candidates - p, axis=1)
    return candidates[int(np.argmin(distances))].copy()


def distance_to_polygon(point_xy, polygon) -> float:
    """Distance (m) from ``point_xy`` to the convex polygon; 0 inside."""
    p = np.asarray(point_xy, dtype=float)
    return float(np.linalg.norm(project_to_polygon(p, polygon) - p))


def lipm_zmp_region(polygon, mass, hand_point, hand_force) -> np.ndarray:
    """(K, 2) the region of LIPM ZMPs ``c - h cdd / g`` the feet can give with a hand force.

    The Newton-Euler equation of :func:`lipm_acceleration` without push makes the
    LIPM ZMP an affine function of the foot CoP Z:
    ``(Z (m g - f_z) + p_xy f_z - p_z f_xy) / (m g)``; this maps the vertices of
    the (convex) foot ``polygon`` (m). mass: kg; hand_point: (3,) m; hand_force:
    (3,) N on the robot. With zero force the polygon comes back unchanged.
    """
    weight = float(mass) * GRAVITY
    p = np.asarray(hand_point, dtype=float)
    f = np.asarray(hand_force, dtype=float)
    vertices = np.asarray(polygon, dtype=float)
    return (vertices * (weight - f[2]) + p[:2] * f[2] - p[2] * f[:2]) / weight


def lipm_acceleration(mass, com_height, com_xy, zmp_xy, hand_point, hand_force,
                      push_force) -> np.ndarray:
    """(2,) CoM acceleration (m/s^2) from Newton-Euler with a given foot CoP.

    Args:
        mass: kg. com_height: h in m. com_xy: (2,) m. zmp_xy: (2,) centre of
        pressure of the feet, m. hand_point: (3,) m. hand_force: (3,) N on the
        robot at the hand. push_force: (3,) N on the robot at the CoM.
    """
    c = np.asarray(com_xy, dtype=float)
    z = np.asarray(zmp_xy, dtype=float)
    p = np.asarray(hand_point, dtype=float)
    f = np.asarray(hand_force, dtype=float)
    F = np.asarray(push_force, dtype=float)
    normal_load = mass * GRAVITY - f[2] - F[2]
    moment = (com_height * F[:2] + (c - z) * normal_load + p[2] * f[:2]
              - (p[:2] - c) * f[2])
    return moment / (mass * com_height)


class SupportGeometry:
    """A convex CCW polygon with what :func:`project_to_polygon` needs, precomputed once.

    The derivative of :class:`LipmPlant` projects the needed centre of pressure onto
    the support polygon on every call, and the polygon changes only at touchdown and
    lift-off: it lives in a cache entry that depends on the discrete state only and is
    rebuilt only when the feet (``key``) change, and :meth:`project` does on Python
    floats what :func:`project_to_polygon` does on arrays (the same operations in the
    same order).

    Attributes:
        vertices: (K, 2) the polygon (m).
        key: what the polygon was built from (the plant's feet and contacts), or None.
    """

    __slots__ = ("vertices", "key", "_rows")

    def __init__(self, polygon, key=None):
        self.vertices = np.asarray(polygon, dtype=float)
        self.key = key
        rolled = np.roll(self.vertices, -1, axis=0)
        rows = []
        for (x0, y0), (x1, y1) in zip(self.vertices.tolist(), rolled.tolist(), strict=True):
            ex, ey = x1 - x0, y1 - y0
            rows.append((x0, y0, ex, ey, max(ex * ex + ey * ey, 1e-300)))
        self._rows = tuple(rows)

    def project(self, px: float, py: float) -> tuple[float, float]:
        """The polygon's point nearest to (px, py) (m), as :func:`project_to_polygon`."""
        rows = self._rows
        inside = True
        for x0, y0, ex, ey, _ in rows:
            if ex * (py - y0) - ey * (px - x0) < 0.0:
                inside = False
                break
        if inside:
            return px, py
        best = (math.inf, px, py)
        for x0, y0, ex, ey, length in rows:
            rx, ry = px - x0, py - y0
            t = (rx * ex + ry * ey) / length
            t = 0.0 if t < 0.0 else (1.0 if t > 1.0 else t)
            qx, qy = x0 + t * ex, y0 + t * ey
            distance = math.hypot(qx - px, qy - py)
            if distance < best[0]:
                best = (distance, qx, qy)
        return best[1], best[2]

    def distance(self, px: float, py: float) -> float:
        """Distance (m) from (px, py) to the polygon; 0 inside (:func:`distance_to_polygon`)."""
        qx, qy = self.project(px, py)
        return math.hypot(qx - px, qy - py)


# ------------------------------------------------------------------- system

_LEFT, _RIGHT = 0, 1
# Discrete state layout.
_FEET = slice(0, 4)  # left xy, right xy (m)
_CONTACT = slice(4, 6)  # left, right on the ground (1/0)
_FALLEN = 6
_FALL_REASON = 7  # index into FALL_REASONS


class LipmPlant(LeafSystem):
    """Reduced robot model for fast closed-loop runs (see the module docstring).

    .. pydrake_system::

        name: LipmPlant
        input_ports:
        - com_desired
        - footstep_plan (optional)
        - push_force (optional)
        - hand_force (optional)
        - hand_point (optional)
        output_ports:
        - com_state
        - zmp
        - fallen
        - foot_state

    Input ports:
        com_desired: (9,) desired CoM position, velocity, acceleration (m, m/s,
            m/s^2) in world, e.g. ``WalkingMpcSystem.com_desired``.
        footstep_plan: a :class:`FootstepPlan` (which feet are down, where the
            landing foot goes); when unconnected the feet stay where they are.
        push_force: (3,) N in world, on the CoM; zero when unconnected.
        hand_force: (3,) N in world, on the robot at ``hand_point``; zero when
            unconnected.
        hand_point: (3,) m in world, with z > 0 where a hand force acts.

    Output ports:
        com_state: (6,) CoM position xyz (m, z = height) and velocity xyz (m/s).
        zmp: (2,) actual centre of pressure of the feet (m), inside the real
            support polygon.
        fallen: (1,) 1.0 once the fall criterion held (latched).
        foot_state: (6,) left foot xy, right foot xy (m), left and right on the
            ground (1/0).

    Non-finite force inputs, and a hand force with ``m g - f_z <= 0.1 m g``
    (the feet would carry almost no load), are treated as zero: nothing
    non-finite is ever integrated.

    Args:
        robot: mass, height and foot size (validated).
        initial_footholds: (2, 2) left and right foot centres at t = 0 (m).
        initial_com_xy: (2,) CoM at t = 0, m (velocity 0).
        kp: CoM position gain in 1/s^2. kd: CoM velocity gain in 1/s.
        update_period_s: foothold and fall-check period in s; the MPC period
            must be a multiple of it so touchdowns land on an update.
        fall_capture_margin_m: fall threshold on the capture point, m.
        body_half_planes: the CoM c (world xy, m) must satisfy ``n . c >= d``
            for each :class:`NoStepHalfPlane` ``(n, d)``, or the robot counts
            as fallen (its body touched a wall).
    """

    def __init__(
        self,
        robot: RobotConfig | None = None,
        initial_footholds=((0.0, 0.1), (0.0, -0.1)),
        initial_com_xy=(0.0, 0.0),
        kp: float = 100.0,
        kd: float = 20.0,
        update_period_s: float = 0.01,
        fall_capture_margin_m: float = 0.5,
        body_half_planes=(),
    ):
        super().__init__()
        self._robot = RobotConfig(**vars(robot)) if robot is not None else RobotConfig()
        self._robot.validate()
        self._mass = self._robot.mass_kg
        self._height = self._robot.com_height_m
        self._omega = math.sqrt(GRAVITY / self._height)
        self._foot = (self._robot.foot_length_m, self._robot.foot_width_m)
        feet = require_finite_array("initial_footholds", initial_footholds, (2, 2))
        com = require_finite_array("initial_com_xy", initial_com_xy, (2,))
        self._kp = require_positive("kp", kp)
        self._kd = require_positive("kd", kd)
        period = require_positive("update_period_s", update_period_s)
        self._fall_margin = require_positive("fall_capture_margin_m", fall_capture_margin_m)
        self._body_half_planes = tuple(
            validated_half_plane(f"body_half_planes[{i}]", h)
            for i, h in enumerate(body_half_planes))
        self._body_rows = tuple((float(normal[0]), float(normal[1]), float(offset))
                                for normal, offset in self._body_half_planes)
        for index, (normal, offset) in enumerate(self._body_half_planes):
            if float(normal @ com) < offset:
                raise ConfigError(
                    f"initial_com_xy={com!r} violates body_half_planes[{index}] "
                    f"(n . c = {float(normal @ com)!r} < d = {offset!r})")

        self._com_desired_port = self.DeclareVectorInputPort("com_desired", 9)
        self._footstep_port = self.DeclareAbstractInputPort(
            "footstep_plan", AbstractValue.Make(_default_footstep_plan(feet))
        )
        self._push_port = self.DeclareVectorInputPort("push_force", 3)
        self._hand_force_port = self.DeclareVectorInputPort("hand_force", 3)
        self._hand_point_port = self.DeclareVectorInputPort("hand_point", 3)

        # c_x, c_y (m), v_x, v_y (m/s): two generalized positions, two velocities.
        self.DeclareContinuousState(BasicVector(np.concatenate([com, np.zeros(2)])), 2, 2, 0)
        initial_discrete = np.zeros(8)
        initial_discrete[_FEET] = feet.reshape(-1)
        initial_discrete[_CONTACT] = 1.0
        self._discrete = self.DeclareDiscreteState(initial_discrete)
        # The real support polygon changes only at touchdown and lift-off: the cache
        # follows the discrete state (rewritten at every update) but rebuilds the polygon
        # only when the feet or their contacts changed, never in a derivative.
        self._support_cache = self.DeclareCacheEntry(
            description="support_geometry",
            value_producer=ValueProducer(
                allocate=lambda: AbstractValue.Make(self._support_geometry(
                    initial_discrete, None)),
                calc=weak_method(self._calc_support_geometry),
            ),
            prerequisites_of_calc={self.xd_ticket()},
        )
        # The hand's force and point are held between the hand's updates: read, checked and
        # reduced to the terms of the dynamics once per change, not in every derivative.
        self._hand_cache = self.DeclareCacheEntry(
            description="hand_terms",
            value_producer=ValueProducer(
                # (f_x, f_y, f_z) N at (x, y, z) m; this one (no force) is never read.
                allocate=lambda: AbstractValue.Make((0.0, 0.0, 0.0, 0.0, 0.0, 1.0)),
                calc=weak_method(self._calc_hand_terms),
            ),
            prerequisites_of_calc={self._hand_force_port.ticket(),
                                   self._hand_point_port.ticket()},
        )
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        self.DeclareInitializationDiscreteUpdateEvent(self._initialize)
        # Forced: the same update on demand (CalcForcedDiscreteVariableUpdate), for tests.
        self.DeclareForcedDiscreteUpdateEvent(self._update)

        inputs = {self._com_desired_port.ticket(), self._push_port.ticket(),
                  self._hand_force_port.ticket(), self._hand_point_port.ticket()}
        state_tickets = {self.xc_ticket(), self.xd_ticket()}
        self._com_state_port = self.DeclareVectorOutputPort(
            "com_state", BasicVector(6), weak_method(self._calc_com_state),
            prerequisites_of_calc={self.xc_ticket()},
        )
        self._zmp_port = self.DeclareVectorOutputPort(
            "zmp", BasicVector(2), weak_method(self._calc_zmp),
            prerequisites_of_calc=inputs | state_tickets,
        )
        self._fallen_port = self.DeclareVectorOutputPort(
            "fallen", BasicVector(1), weak_method(self._calc_fallen),
            prerequisites_of_calc={self.xd_ticket()},
        )

        self._foot_state_port = self.DeclareVectorOutputPort(
            "foot_state", BasicVector(6), weak_method(self._calc_foot_state),
            prerequisites_of_calc={self.xd_ticket()},
        )

    # ------------------------------------------------------------------ access
    def get_com_desired_input_port(self):
        return self._com_desired_port

    def get_footstep_plan_input_port(self):
        return self._footstep_port

    def get_push_force_input_port(self):
        return self._push_port

    def get_hand_force_input_port(self):
        return self._hand_force_port

    def get_hand_point_input_port(self):
        return self._hand_point_port

    def get_com_state_output_port(self):
        return self._com_state_port

    def get_zmp_output_port(self):
        return self._zmp_port

    def get_fallen_output_port(self):
        return self._fallen_port

    def get_foot_state_output_port(self):
        return self._foot_state_port

    def set_com_state(self, context, com_xy, velocity_xy=(0.0, 0.0)) -> None:
        """Sets the CoM position (m) and velocity (m/s); ConfigError if non-finite."""
        c = require_finite_array("com_xy", com_xy, (2,))
        v = require_finite_array("velocity_xy", velocity_xy, (2,))
        context.SetContinuousState(np.concatenate([c, v]))

    def footholds(self, context) -> np.ndarray:
        """(2, 2) left and right foot centres (m) in ``context``."""
        return context.get_discrete_state(self._discrete).get_value()[_FEET].reshape(2, 2).copy()

    def support(self, context) -> np.ndarray:
        """(K, 2) the real support polygon in ``context`` (m)."""
        xd = context.get_discrete_state(self._discrete).get_value()
        return self._polygon(xd)

    # ------------------------------------------------------------------ physics
    def _polygon(self, xd) -> np.ndarray:
        feet = xd[_FEET].reshape(2, 2)
        down = [feet[i] for i in (_LEFT, _RIGHT) if xd[_CONTACT][i] > 0.5]
        if not down:  # cannot happen with a gait plan; keep both rather than none
            down = [feet[_LEFT], feet[_RIGHT]]
        return support_polygon(down, *self._foot)

    def _support_geometry(self, xd, previous: SupportGeometry | None) -> SupportGeometry:
        """The support polygon of the discrete state ``xd``: ``previous`` when it was built
        from the same feet and contacts, else a new one."""
        key = tuple(xd[:_CONTACT.stop].tolist())
        if previous is not None and previous.key == key:
            return previous
        return SupportGeometry(self._polygon(xd), key)

    def _calc_support_geometry(self, context, value):
        xd = context.get_discrete_state(self._discrete).get_value()
        previous = value.get_value()
        geometry = self._support_geometry(xd, previous)
        if geometry is not previous:
            value.set_value(geometry)

    @staticmethod
    def _read(port, context, default) -> list:
        """The port's value as floats; ``default`` when unconnected or non-finite."""
        if not port.HasValue(context):
            return list(default)
        value = port.Eval(context).tolist()
        return value if all(map(math.isfinite, value)) else list(default)

    def _calc_hand_terms(self, context, value):
        hand_force = self._read(self._hand_force_port, context, (0.0, 0.0, 0.0))
        hand_point = self._read(self._hand_point_port, context, (0.0, 0.0, 1.0))
        weight = self._mass * GRAVITY
        if weight - hand_force[2] <= 0.1 * weight or hand_point[2] <= 0.0:
            hand_force = [0.0, 0.0, 0.0]
        value.set_value((*hand_force, *hand_point))

    def _push(self, context, hand_fz: float) -> list:
        """The push (N) as floats, its vertical part dropped when the feet would carry
        less than a tenth of the weight with the hand's vertical force ``hand_fz``."""
        push = self._read(self._push_port, context, (0.0, 0.0, 0.0))
        weight = self._mass * GRAVITY
        if weight - push[2] - hand_fz <= 0.1 * weight:
            push[2] = 0.0
        return push

    def _zmp_and_acceleration(self, context):
        """The feet's centre of pressure (m), the CoM acceleration (m/s^2) and the CoM
        velocity (m/s), as tuples.

        The same arithmetic as :func:`project_to_polygon` and :func:`lipm_acceleration`,
        on Python floats with the polygon and the hand's terms from their caches: this
        runs in every derivative.
        """
        cx, cy, vx, vy = context.get_continuous_state_vector().CopyToVector().tolist()
        desired = self._com_desired_port.Eval(context).tolist()
        if not all(map(math.isfinite, desired)):
            desired = [cx, cy, self._height, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        fx, fy, fz, hx, hy, hz = self._hand_cache.Eval(context)
        push = self._push(context, fz)
        kp, kd = self._kp, self._kd
        command_x = desired[6] + kp * (desired[0] - cx) + kd * (desired[3] - vx)
        command_y = desired[7] + kp * (desired[1] - cy) + kd * (desired[4] - vy)
        # Paper eq. 3: the foot CoP that realizes `command` given the hand force.
        mass, height = self._mass, self._height
        weight = mass * GRAVITY
        load = weight - fz
        needed_x = (weight * cx - mass * height * command_x + hz * fx - hx * fz) / load
        needed_y = (weight * cy - mass * height * command_y + hz * fy - hy * fz) / load
        support = self._support_cache.Eval(context)
        zx, zy = support.project(needed_x, needed_y)
        normal_load = weight - fz - push[2]
        scale = mass * height
        ax = (height * push[0] + (cx - zx) * normal_load + hz * fx - (hx - cx) * fz) / scale
        ay = (height * push[1] + (cy - zy) * normal_load + hz * fy - (hy - cy) * fz) / scale
        return (zx, zy), (ax, ay), (vx, vy)

    def DoCalcTimeDerivatives(self, context, derivatives):  # noqa: N802 (Drake's name)
        _, (ax, ay), (vx, vy) = self._zmp_and_acceleration(context)
        derivatives.get_mutable_vector().SetFromVector([vx, vy, ax, ay])

    # ------------------------------------------------------------------ events
    def _initialize(self, context, discrete_state):
        self._update(context, discrete_state)

    def _update(self, context, discrete_state):
        xd = context.get_discrete_state(self._discrete).get_value().copy()
        # Unconnected: the feet stay as they are (both down by default).
        plan = self._footstep_port.Eval(context) if self._footstep_port.HasValue(context) else None
        if isinstance(plan, FootstepPlan):
            stance = _LEFT if plan.stance_side == "left" else _RIGHT
            other = 1 - stance
            contact = np.zeros(2)
            contact[stance] = 1.0
            contact[other] = 1.0 if plan.in_double_support else 0.0
            feet = xd[_FEET].reshape(2, 2)
            targets = {stance: plan.stance_position_xy, other: plan.swing_start_xy}
            for foot in (_LEFT, _RIGHT):
                landing = contact[foot] > 0.5 and xd[_CONTACT][foot] < 0.5
                target = np.asarray(targets[foot], dtype=float)
                if landing and np.all(np.isfinite(target)):
                    feet[foot] = target
            xd[_FEET] = feet.reshape(-1)
            xd[_CONTACT] = contact
        if xd[_FALLEN] < 0.5:
            x = context.get_continuous_state_vector().CopyToVector().tolist()
            reason = self._fall_reason_now(context, x, xd)
            if reason:
                xd[_FALLEN] = 1.0
                xd[_FALL_REASON] = float(reason)
        discrete_state.get_mutable_vector(self._discrete).SetFromVector(xd)

    def _fall_reason_now(self, context, x, xd) -> int:
        """Index into FALL_REASONS of the first fall criterion that holds now (0: none),
        for the continuous state ``x`` (4 floats) and this update's discrete state ``xd``."""
        if not all(map(math.isfinite, x)):
            return 3
        cx, cy, vx, vy = x
        for nx, ny, offset in self._body_rows:
            if nx * cx + ny * cy < offset:
                return 2
        fx, fy, fz, hx, hy, hz = self._hand_cache.Eval(context)
        support = self._support_geometry(xd, self._support_cache.Eval(context))
        # The region of lipm_zmp_region is the polygon scaled by s = (m g - f_z) / (m g)
        # (> 0.1: see _calc_hand_terms) about the origin and shifted by o, so the capture
        # point's distance to it is s times the distance of (xi - o) / s to the polygon.
        weight = self._mass * GRAVITY
        s = (weight - fz) / weight
        ox, oy = (hx * fz - hz * fx) / weight, (hy * fz - hz * fy) / weight
        xi_x, xi_y = cx + vx / self._omega, cy + vy / self._omega
        if s * support.distance((xi_x - ox) / s, (xi_y - oy) / s) > self._fall_margin:
            return 1
        return 0

    def fall_reason(self, context) -> str | None:
        """Why the latched fall flag rose (:data:`FALL_REASONS`); None while standing."""
        xd = context.get_discrete_state(self._discrete).get_value()
        return FALL_REASONS[int(round(xd[_FALL_REASON]))]

    # ----------------------------------------------------------------- outputs
    def _calc_com_state(self, context, output):
        x = context.get_continuous_state_vector().CopyToVector()
        output.SetFromVector([x[0], x[1], self._height, x[2], x[3], 0.0])

    def _calc_zmp(self, context, output):
        zmp, _, _ = self._zmp_and_acceleration(context)
        output.SetFromVector(zmp)

    def _calc_foot_state(self, context, output):
        xd = context.get_discrete_state(self._discrete).get_value()
        output.SetFromVector(xd[:6])

    def _calc_fallen(self, context, output):
        xd = context.get_discrete_state(self._discrete).get_value()
        output.SetFromVector([xd[_FALLEN]])


def _default_footstep_plan(feet: np.ndarray) -> FootstepPlan:
    """Both feet down at their initial place (the model value of the input port)."""
    return FootstepPlan(
        time_s=0.0, stance_side="left", stance_position_xy=feet[_LEFT].copy(),
        swing_side="right", swing_start_xy=feet[_RIGHT].copy(), in_double_support=True,
        next_footstep=None, liftoff_time_s=math.inf, touchdown_time_s=math.inf, gait_phase=0.0,
    )


__all__ = [
    "FALL_REASONS",
    "LipmPlant",
    "convex_hull",
    "distance_to_polygon",
    "foot_corners",
    "lipm_acceleration",
    "lipm_zmp_region",
    "project_to_polygon",
    "support_polygon",
]
