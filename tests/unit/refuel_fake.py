"""A kinematic fake of the arm at the UARRSI port, for the refuelling task's unit tests: no
MuJoCo, no dynamics. The tool tip goes where the set point x0 puts it unless the port's
geometry stops it; the interface force is then Hogan's steady-state K (x0 - x), and a face
resting on the port's rim has the contact moment of its touch point. It answers the calls
of :class:`forcer.task.arm.ServoArm` (``read``, ``run_chunk``, ``move_to_pose``, ``law``,
``servo_period_s``, ``sensor_to_tip_m``, ``stiffness_W_N_per_m``, ``start_hold_W``).

The port model (``true``, a PortEstimate of where the port really is): the slipway's ramp
holds the nozzle's lowest rim point above its plane up to the lip; past the mouth the tip
enters the bore if it was in line with it (within the clearance of its axis; on the low side
as it comes over the lip), and is then held within the clearance; otherwise the face rests
on the rim where it met it (the tip at the mouth's plane). In the bore the closed poppet's
face stops the tip until the push exceeds its preload; then its spring gives, up to the full
stroke. With ``latch_holds`` the latch, once engaged, holds the nozzle in.
"""

from __future__ import annotations

import numpy as np

from forcer.errors import SafetyStop
from forcer.task.arm import Reading
from forcer.task.port import PortEstimate

SERVO_PERIOD_S = 0.002
K_N_PER_M = 1000.0
NOZZLE_RADIUS_M = 0.0324
CLEARANCE_M = 0.00127
POPPET_PRELOAD_N = 40.0
POPPET_RATE_N_PER_M = 1500.0
LATCH_MARGIN_M = 0.0005
# how far below the bore's lower wall line the tip may be and still enter: a nozzle riding
# over the lip comes from the ramp, which lies below that line (by a fraction of a
# millimetre in a chunk's travel)
LIP_SLACK_M = 0.0005
SENSOR_TO_TIP_M = 0.33338

# the nominal port of the tests (the experiment's mock-up has its mouth near here); its lip
# is the bottom of the mouth, the port's radius down from its centre
MOUTH_W_M = np.array([-0.85, 0.15, -0.05])
DOWN_W = PortEstimate(mouth_W_m=(0.0, 0.0, 0.0), lip_W_m=(0.0, 0.0, 0.0)).down
ESTIMATE = PortEstimate(mouth_W_m=tuple(MOUTH_W_M),
                        lip_W_m=tuple(MOUTH_W_M + (NOZZLE_RADIUS_M + CLEARANCE_M) * DOWN_W))


def port_off_by(move_W_m, bore_W_m=(0.0, 0.0, 0.0)) -> PortEstimate:
    """The true port: the estimate moved by ``move_W_m`` (mock-up and all); ``bore_W_m``
    moves the bore alone (the mouth, not the lip and the ramp)."""
    true = ESTIMATE.shifted(np.asarray(move_W_m, dtype=float))
    return PortEstimate(mouth_W_m=tuple(true.mouth + np.asarray(bore_W_m, float)),
                        lip_W_m=true.lip_W_m)


def tool_along(u) -> np.ndarray:
    """A tool rotation whose z axis (the nozzle's) is ``u``."""
    z = np.asarray(u, dtype=float) / np.linalg.norm(u)
    y = np.array([0.0, 1.0, 0.0])
    x = np.cross(y, z)
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


class FakePortArm:
    """The fake arm.

    Args:
        true: where the port really is (default: where the estimate says).
        law: ``six-dof`` or ``simplified`` (the 2-DOF law: y stays the start's, the tool
            keeps its start orientation).
        R_start: the tool's start orientation (default: the nozzle along the estimated axis).
        latch_holds: the latch, once engaged, holds the nozzle in (a pull-out under tension).
    """

    def __init__(self, true: PortEstimate | None = None, law: str = "six-dof",
                 R_start=None, latch_holds: bool = False) -> None:
        self.true = ESTIMATE if true is None else true
        self.law = law
        self.servo_period_s = SERVO_PERIOD_S
        self.sensor_to_tip_m = SENSOR_TO_TIP_M
        self.stiffness_W_N_per_m = K_N_PER_M * np.eye(3)
        p = ESTIMATE      # the start: 0.1 m above the default settings' approach point
        self.x = p.lip + 0.15 * p.up_ramp + (0.03 + 0.1) * p.ramp_normal - NOZZLE_RADIUS_M * p.down
        self.R = tool_along(p.u) if R_start is None else np.array(R_start, dtype=float)
        self.start_hold_W = self.pose()
        self.y_plane = self.x[1]
        self.latch_holds = latch_holds
        self.latched = False
        self.in_bore = False          # the tip past the mouth, inside the bore
        self.poppet_preload_N = POPPET_PRELOAD_N
        self.cycles = 0
        self.F_int = np.zeros(6)
        self.stuck = lambda: False    # () -> true: the tip stays where it is (a stuck arm)
        self.disturbance = None       # (arm) -> a wrench (6) added to the reading
        self.stop_after_s = None      # a SafetyStop past this time (the coordinator's stop)
        self.moves = []               # the joint-space moves: (X_WT, duration_s, settle_s)
        self.chunks = 0

    # -- the arm's calls ------------------------------------------------------------------
    def pose(self) -> np.ndarray:
        X = np.eye(4)
        X[:3, :3], X[:3, 3] = self.R, self.x
        return X

    def read(self) -> Reading:
        F = self.F_int.copy()
        if self.disturbance is not None:
            F = F + np.asarray(self.disturbance(self), dtype=float)
        return Reading(self.cycles * SERVO_PERIOD_S, self.pose(), self.x.copy(), F)

    def run_chunk(self, x0_from_W_m, x0_to_W_m, n_cycles: int, hold_W=None) -> None:
        if self.stop_after_s is not None and self.cycles * SERVO_PERIOD_S > self.stop_after_s:
            raise SafetyStop("MAXFOR: over-force (fake)")
        self.cycles += n_cycles
        self.chunks += 1
        x0 = np.array(x0_to_W_m, dtype=float)
        if self.law == "six-dof":
            assert hold_W is not None
            x0[1] = hold_W[1, 3]
            self.R = np.array(hold_W[:3, :3])
        else:
            assert hold_W is None
            x0[1] = self.y_plane       # y is not commanded: joint 1 held stiff
        if not self.stuck():
            self.x, M = self._resolve(x0)
        else:
            M = np.zeros(3)
        self.F_int = np.concatenate([K_N_PER_M * (x0 - self.x), M])

    def move_to_pose(self, X_WT, duration_s: float, settle_s: float) -> None:
        self.moves.append((np.array(X_WT), duration_s, settle_s))
        self.cycles += round((duration_s + settle_s) / SERVO_PERIOD_S)
        self.x, self.R = np.array(X_WT[:3, 3]), np.array(X_WT[:3, :3])
        self.F_int = np.zeros(6)

    # -- the port's geometry --------------------------------------------------------------
    def depth(self, x) -> float:
        return float((x - self.true.mouth) @ self.true.u)

    def radial(self, x) -> np.ndarray:
        rel = x - self.true.mouth
        return rel - (rel @ self.true.u) * self.true.u

    def in_line(self, x) -> bool:
        """The tip within the clearance of the bore's axis across the slipway and upwards,
        and at most LIP_SLACK_M beyond it downwards (what lets the face in)."""
        rho = self.radial(x)
        across, down = float(rho @ self.true.side), float(rho @ self.true.down)
        return abs(across) <= CLEARANCE_M + 1e-9 and \
            -CLEARANCE_M - 1e-9 <= down <= CLEARANCE_M + LIP_SLACK_M

    def _resolve(self, x0):
        """Where the tip ends for the set point x0, and the contact moment about the tip."""
        p, x, M = self.true, x0.copy(), np.zeros(3)
        d = self.depth(x)
        self.in_bore = d > 0 and (self.in_bore or self.in_line(self.x))
        if self.in_bore:                              # in the bore: its walls
            rho = self.radial(x)
            off = float(np.linalg.norm(rho))
            if off > CLEARANCE_M:
                x -= rho * (1 - CLEARANCE_M / off)
            x -= (d - self._poppet(d)) * p.u
            return x, M
        if d > 0:                                     # the face on the rim: it stays there
            x = self.x - self.depth(self.x) * p.u
            rho = self.radial(self.x)
            touch = NOZZLE_RADIUS_M * rho / max(float(np.linalg.norm(rho)), 1e-12)
            F_a = K_N_PER_M * float((x0 - x) @ p.u)
            return x, F_a * np.cross(touch, p.u)
        rim = x + NOZZLE_RADIUS_M * p.down            # outside: the ramp, up to the lip
        if (rim - p.lip) @ p.up_ramp >= 0:
            h = float((rim - p.lip) @ p.ramp_normal)
            if h < 0:
                x -= h * p.ramp_normal
        return x, M

    def _poppet(self, d: float) -> float:
        """The tip's depth in the bore against the poppet for a set point ``d`` deep."""
        face, stroke = self.true.poppet_depth_m, self.true.poppet_stroke_m
        latch = face + stroke - LATCH_MARGIN_M
        if d <= face:
            depth = d
        elif d - face <= self.poppet_preload_N / K_N_PER_M:
            depth = face
        else:
            depth = min((K_N_PER_M * d + POPPET_RATE_N_PER_M * face - self.poppet_preload_N)
                        / (K_N_PER_M + POPPET_RATE_N_PER_M), face + stroke)
        if self.latch_holds and self.latched:
            depth = max(depth, latch)
        self.latched = self.latched or depth >= latch
        return depth
