"""Auto modes (PX4 navigator stand-in): Hold, Takeoff, Land, Return, as smooth NED targets,
and Position control with centred sticks (the offboard-loss fallback without RC).

Each mode moves a "carrot" setpoint toward its goal with PX4's speed and acceleration limits
(horizontal and vertical separately, decelerating so as to stop at the goal) and hands the
carrot's position and velocity to the flight controller as position + feed-forward. Landing
descends with a velocity setpoint: ``MPC_Z_V_AUTO_DN`` above ``MPC_LAND_ALT1``,
``MPC_LAND_SPEED`` below ``MPC_LAND_ALT2``, linear in between (PX4 ``FlightTaskAuto``).
Return: climb to ``RTL_RETURN_ALT`` above home (or stay higher), fly home at
``MPC_XY_CRUISE``, descend to ``RTL_DESCEND_ALT`` when above it, land. Yaw is held at the
mode's entry heading (PX4 would turn toward the waypoint; a client cannot rely on either).
Position control with no stick input (PX4 v1.16 SIH after offboard loss, measured): brake to a
stop, hold that horizontal position and sink at ``POSCTL_SINK_M_S``.
"""

from __future__ import annotations

import math
from enum import Enum

from sim_bridge.autopilot.frames import Vec3
from sim_bridge.autopilot.modes import NavState
from sim_bridge.autopilot.params import ParamStore

NAN = math.nan
#: Sink rate (m/s, down) of PX4 v1.16 SIH in POSCTL with no manual control input (offboard-loss
#: fallback, no RC/joystick): 0.67-0.69 m/s in three runs on ../shared/px4-sitl (reference:
#: about 0.5 m/s).
POSCTL_SINK_M_S = 0.67


class RtlPhase(Enum):
    CLIMB = "climb"
    RETURN = "return"
    DESCEND = "descend"
    LAND = "land"


class NavEvent(Enum):
    """Things the navigator tells the commander."""

    TAKEOFF_DONE = "takeoff_done"


def _approach(speed: float, dist: float, v_max: float, acc: float, dt: float) -> float:
    """Next speed toward a goal dist away: accelerate, cap, and brake to stop at the goal."""
    return max(0.0, min(v_max, speed + acc * dt, math.sqrt(2.0 * acc * max(dist, 0.0))))


class Carrot:
    """A setpoint moving toward a goal (NED) under horizontal / vertical speed and accel limits."""

    def __init__(self) -> None:
        self.pos: list[float] = [0.0, 0.0, 0.0]
        self.vel: list[float] = [0.0, 0.0, 0.0]

    def reset(self, pos: Vec3, vel: Vec3 = (0.0, 0.0, 0.0)) -> None:
        self.pos = [pos[0], pos[1], pos[2]]
        self.vel = [vel[0], vel[1], vel[2]]

    def step(
        self,
        goal: Vec3,
        dt: float,
        v_xy: float,
        v_up: float,
        v_down: float,
        a_xy: float,
        a_z: float,
    ) -> None:
        """Advance by dt toward goal (m) with the given speed (m/s) and accel (m/s^2) limits."""
        dn = goal[0] - self.pos[0]
        de = goal[1] - self.pos[1]
        dist_xy = math.hypot(dn, de)
        if dist_xy > 1e-9:
            speed = _approach(math.hypot(self.vel[0], self.vel[1]), dist_xy, v_xy, a_xy, dt)
            step = min(speed * dt, dist_xy)
            un, ue = dn / dist_xy, de / dist_xy
            self.pos[0] += un * step
            self.pos[1] += ue * step
            self.vel[0], self.vel[1] = un * speed, ue * speed
            if step >= dist_xy:
                self.vel[0] = self.vel[1] = 0.0
        else:
            self.pos[0], self.pos[1] = goal[0], goal[1]
            self.vel[0] = self.vel[1] = 0.0
        dd = goal[2] - self.pos[2]
        if abs(dd) > 1e-9:
            v_max = v_down if dd > 0.0 else v_up
            speed = _approach(abs(self.vel[2]), abs(dd), v_max, a_z, dt)
            step = min(speed * dt, abs(dd))
            sign = 1.0 if dd > 0.0 else -1.0
            self.pos[2] += sign * step
            self.vel[2] = sign * speed if step < abs(dd) else 0.0
        else:
            self.pos[2] = goal[2]
            self.vel[2] = 0.0

    def reached(self, goal: Vec3) -> bool:
        return (
            abs(goal[0] - self.pos[0]) < 1e-6
            and abs(goal[1] - self.pos[1]) < 1e-6
            and abs(goal[2] - self.pos[2]) < 1e-6
        )


class Navigator:
    """Target generator for the auto nav states; owns no mode logic beyond its own phases.

    After :meth:`step`, ``pos_ned_m`` / ``vel_ned_m_s`` (NaN per axis = not requested) and
    ``yaw_ned_rad`` hold the target; ``idle`` means "on the ground, motors at idle".
    """

    def __init__(self, params: ParamStore) -> None:
        self.params = params
        self.carrot = Carrot()
        self.goal: Vec3 = (0.0, 0.0, 0.0)
        self.yaw_ned_rad = 0.0
        self.pos_ned_m: Vec3 = (NAN, NAN, NAN)
        self.vel_ned_m_s: Vec3 = (NAN, NAN, NAN)
        self.idle = True
        self.rtl_phase = RtlPhase.CLIMB
        self.land_point: tuple[float, float] = (0.0, 0.0)
        self._state = NavState.AUTO_LOITER

    # -- entry ---------------------------------------------------------------------------------
    def start(
        self,
        state: NavState,
        pos: Vec3,
        vel: Vec3,
        yaw_ned_rad: float,
        landed: bool,
        home: Vec3,
        takeoff_down_m: float | None = None,
    ) -> None:
        """Enter ``state`` from the vehicle's current position/velocity (NED) and heading.

        ``takeoff_down_m`` is the takeoff goal's NED down coordinate (None: MIS_TAKEOFF_ALT
        above home).
        """
        p = self.params
        self._state = state
        self.yaw_ned_rad = yaw_ned_rad
        self.carrot.reset(pos, (0.0, 0.0, 0.0) if landed else vel)
        if state == NavState.AUTO_TAKEOFF:
            down = home[2] - p["MIS_TAKEOFF_ALT"] if takeoff_down_m is None else takeoff_down_m
            self.goal = (pos[0], pos[1], min(down, pos[2]))
        elif state in (NavState.AUTO_LAND, NavState.DESCEND):
            self.land_point = (pos[0], pos[1])
        elif state == NavState.AUTO_RTL:
            self.rtl_phase = RtlPhase.CLIMB
            self.goal = (pos[0], pos[1], min(pos[2], home[2] - p["RTL_RETURN_ALT"]))
        else:  # Hold / Position with centred sticks: stop where braking ends
            a = p["MPC_ACC_HOR"]
            speed = math.hypot(vel[0], vel[1])
            k = 0.0 if landed else speed / (2.0 * a)
            self.goal = (pos[0] + vel[0] * k, pos[1] + vel[1] * k, pos[2] if landed else
                         pos[2] + vel[2] * abs(vel[2]) / (2.0 * p["MPC_ACC_DOWN_MAX"]))

    def set_goal(self, goal: Vec3, yaw_ned_rad: float | None = None) -> None:
        """New Hold goal (takeoff end point, DO_REPOSITION)."""
        self.goal = goal
        if yaw_ned_rad is not None and math.isfinite(yaw_ned_rad):
            self.yaw_ned_rad = yaw_ned_rad

    # -- stepping ------------------------------------------------------------------------------
    def _move(self, dt: float, v_xy: float, v_up: float, v_down: float) -> None:
        p = self.params
        self.carrot.step(self.goal, dt, v_xy, v_up, v_down, p["MPC_ACC_HOR"], p["MPC_ACC_UP_MAX"])
        self.pos_ned_m = (self.carrot.pos[0], self.carrot.pos[1], self.carrot.pos[2])
        self.vel_ned_m_s = (self.carrot.vel[0], self.carrot.vel[1], self.carrot.vel[2])

    def _land_speed(self, height_m: float) -> float:
        p = self.params
        fast, slow = p["MPC_Z_V_AUTO_DN"], p["MPC_LAND_SPEED"]
        alt1, alt2 = p["MPC_LAND_ALT1"], p["MPC_LAND_ALT2"]
        if height_m >= alt1:
            return fast
        if height_m <= alt2 or alt1 <= alt2:
            return slow
        return slow + (fast - slow) * (height_m - alt2) / (alt1 - alt2)

    def _land(self, pos: Vec3, home: Vec3) -> None:
        height = home[2] - pos[2]
        self.pos_ned_m = (self.land_point[0], self.land_point[1], NAN)
        self.vel_ned_m_s = (0.0, 0.0, self._land_speed(height))

    def step(self, pos: Vec3, home: Vec3, landed: bool, dt: float) -> NavEvent | None:
        """Advance the current auto mode by dt (s) with the vehicle at ``pos`` (NED, m)."""
        p = self.params
        state = self._state
        cruise = min(p["MPC_XY_CRUISE"], p["MPC_XY_VEL_MAX"])
        up = min(p["MPC_Z_V_AUTO_UP"], p["MPC_Z_VEL_MAX_UP"])
        down = min(p["MPC_Z_V_AUTO_DN"], p["MPC_Z_VEL_MAX_DN"])
        self.idle = False
        if state == NavState.AUTO_TAKEOFF:
            self._move(dt, cruise, p["MPC_TKO_SPEED"], down)
            if abs(pos[2] - self.goal[2]) < p["NAV_MC_ALT_RAD"] and self.carrot.reached(self.goal):
                return NavEvent.TAKEOFF_DONE
            return None
        if landed and state != NavState.AUTO_TAKEOFF:
            self.idle = True
            return None
        if state in (NavState.AUTO_LAND, NavState.DESCEND):
            self._land(pos, home)
        elif state == NavState.POSCTL:
            self.goal = (self.goal[0], self.goal[1], self.carrot.pos[2])
            self._move(dt, cruise, up, down)
            self.pos_ned_m = (self.carrot.pos[0], self.carrot.pos[1], NAN)
            self.vel_ned_m_s = (self.carrot.vel[0], self.carrot.vel[1], POSCTL_SINK_M_S)
        elif state == NavState.AUTO_RTL:
            self._rtl(pos, home, dt, cruise, up, down)
        else:
            self._move(dt, cruise, up, down)
        return None

    def _rtl(self, pos: Vec3, home: Vec3, dt: float, cruise: float, up: float, down: float) -> None:
        p = self.params
        if self.rtl_phase == RtlPhase.CLIMB:
            self._move(dt, cruise, up, down)
            if self.carrot.reached(self.goal) and abs(pos[2] - self.goal[2]) < p["NAV_MC_ALT_RAD"]:
                self.rtl_phase = RtlPhase.RETURN
                self.goal = (home[0], home[1], self.goal[2])
        elif self.rtl_phase == RtlPhase.RETURN:
            self._move(dt, cruise, up, down)
            if self.carrot.reached(self.goal) and math.hypot(
                pos[0] - home[0], pos[1] - home[1]
            ) < p["NAV_ACC_RAD"]:
                descend_down = home[2] - p["RTL_DESCEND_ALT"]
                if self.goal[2] < descend_down:
                    self.rtl_phase = RtlPhase.DESCEND
                    self.goal = (home[0], home[1], descend_down)
                else:
                    self.rtl_phase = RtlPhase.LAND
                    self.land_point = (home[0], home[1])
        elif self.rtl_phase == RtlPhase.DESCEND:
            self._move(dt, cruise, up, down)
            if self.carrot.reached(self.goal) and abs(pos[2] - self.goal[2]) < p["NAV_MC_ALT_RAD"]:
                self.rtl_phase = RtlPhase.LAND
                self.land_point = (home[0], home[1])
        if self.rtl_phase == RtlPhase.LAND:
            self._land(pos, home)
