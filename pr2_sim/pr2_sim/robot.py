"""The PR2's joints, home pose and arms, and inverse kinematics for the grippers.

IK is damped least squares on the arm's 7 joints, run on a scratch MjData so the
simulated state is never touched; joint limits are enforced by clamping and several
seed postures are tried.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

ARM_JOINTS = ("shoulder_pan", "shoulder_lift", "upper_arm_roll", "elbow_flex",
              "forearm_roll", "wrist_flex", "wrist_roll")
GRIPPER_OPEN = 0.045   # finger travel from the centre line: 9 cm between the pads
GRIPPER_CLOSED = 0.0

HEAD_PAN_JOINT = "head_pan_joint"
HEAD_PAN_ACTUATOR = "head_pan"

# The course's world joint: the base's yaw about the world's vertical, commanded in radians.
# The PR2's base turns at up to about 1 rad/s; the servo is rate-limited below that so a
# quarter turn to a wing takes about two seconds, as the course's robot does.
WORLD_JOINT = "world_joint"
WORLD_JOINT_ACTUATOR = "world_joint_controller"
WORLD_JOINT_SPEED = 0.8  # rad/s

# The reference camera mount (the facts): the head camera's optical centre in the world and
# its pitch below the horizontal, looking along +x. HOME puts the robot's camera there (the
# camera tests check the model against these numbers); robot-less worlds (the capture
# station) and the analytic renderer place their camera here directly.
CAMERA_MOUNT_POSITION = (0.015, 0.022, 1.39)
CAMERA_MOUNT_PITCH = 0.75


def camera_axes(pitch: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(right, up, forward)``, unit world vectors of a camera looking along +x and
    ``pitch`` rad below the horizontal (the head's view at yaw 0): right is -y."""
    forward = np.array([np.cos(pitch), 0.0, -np.sin(pitch)])
    up = np.array([np.sin(pitch), 0.0, np.cos(pitch)])
    return np.array([0.0, -1.0, 0.0]), up, forward

# Torso up 0.2 m and the head tilted down by the mount's pitch: the camera at the mount.
# Arms folded up beside the shoulders, out of the camera's view and above the tables.
HOME = {
    "world_joint": 0.0,
    "torso_lift_joint": 0.2,
    "head_pan_joint": 0.0,
    "head_tilt_joint": CAMERA_MOUNT_PITCH,
    "r_shoulder_pan_joint": -1.5, "r_shoulder_lift_joint": -0.3, "r_upper_arm_roll_joint": 0.0,
    "r_elbow_flex_joint": -2.0, "r_forearm_roll_joint": 0.0, "r_wrist_flex_joint": -0.3,
    "r_wrist_roll_joint": 0.0,
    "l_shoulder_pan_joint": 1.5, "l_shoulder_lift_joint": -0.3, "l_upper_arm_roll_joint": 0.0,
    "l_elbow_flex_joint": -2.0, "l_forearm_roll_joint": 0.0, "l_wrist_flex_joint": -0.3,
    "l_wrist_roll_joint": 0.0,
}


@dataclass(frozen=True)
class Arm:
    name: str          # "left" | "right"
    prefix: str        # "l" | "r"

    @property
    def joints(self) -> tuple[str, ...]:
        return tuple(f"{self.prefix}_{j}_joint" for j in ARM_JOINTS)

    @property
    def actuators(self) -> tuple[str, ...]:
        return tuple(f"{self.prefix}_{j}" for j in ARM_JOINTS)

    @property
    def gripper_actuator(self) -> str:
        return f"{self.prefix}_gripper"

    @property
    def finger_joint(self) -> str:
        return f"{self.prefix}_gripper_l_finger_joint"

    @property
    def finger_geoms(self) -> tuple[str, str]:
        return (f"{self.prefix}_gripper_l_finger_pad", f"{self.prefix}_gripper_r_finger_pad")

    @property
    def tool_site(self) -> str:
        return f"{self.prefix}_gripper_tool_frame"

    @property
    def palm_body(self) -> str:
        return f"{self.prefix}_gripper_palm_link"

    @property
    def side(self) -> float:
        """+1 for the left arm, -1 for the right (the sign of y on its side)."""
        return 1.0 if self.prefix == "l" else -1.0


ARMS = {"left": Arm("left", "l"), "right": Arm("right", "r")}


def apply_home(model: mujoco.MjModel, data: mujoco.MjData) -> None:
    """Put the robot in its home pose and point every actuator at it."""
    for joint, value in HOME.items():
        data.qpos[model.joint(joint).qposadr[0]] = value
    for arm in ARMS.values():
        data.qpos[model.joint(arm.finger_joint).qposadr[0]] = GRIPPER_OPEN
        data.qpos[model.joint(f"{arm.prefix}_gripper_r_finger_joint").qposadr[0]] = GRIPPER_OPEN
    for i in range(model.nu):
        joint_id = model.actuator_trnid[i, 0]
        data.ctrl[i] = data.qpos[model.jnt_qposadr[joint_id]]


def gripper_rotation(finger_direction_yaw: float, down: np.ndarray | None = None) -> np.ndarray:
    """Gripper orientation (columns x, y, z in the world) pointing down (approach along -z)
    with the fingers closing along the horizontal direction at ``finger_direction_yaw``."""
    x_axis = np.array([0.0, 0.0, -1.0]) if down is None else down
    y_axis = np.array([math.cos(finger_direction_yaw), math.sin(finger_direction_yaw), 0.0])
    z_axis = np.cross(x_axis, y_axis)
    return np.stack([x_axis, y_axis, z_axis], axis=1)


def side_rotation(approach_yaw: float, flip: bool = False) -> np.ndarray:
    """Gripper orientation approaching horizontally along ``approach_yaw`` with the fingers
    closing horizontally across it (an upright object stays upright in the hand); ``flip``
    rolls the hand over (the same grasp, the wrist turned half a turn)."""
    approach = np.array([math.cos(approach_yaw), math.sin(approach_yaw), 0.0])
    return gripper_rotation(approach_yaw + (-math.pi / 2 if flip else math.pi / 2), down=approach)


@dataclass(frozen=True)
class IKResult:
    q: np.ndarray
    position_error: float
    rotation_error: float

    def ok(self, position_tol: float = 0.01, rotation_tol: float = 0.1) -> bool:
        return self.position_error <= position_tol and self.rotation_error <= rotation_tol


@dataclass(frozen=True)
class Reach:
    """The reach check's answer for a list of poses: ``miss`` is the index of the first pose
    the arm cannot reach (None: all reached), ``worst`` the IK result with the largest
    position error (the one of ``miss`` when there is one)."""

    miss: int | None
    worst: IKResult

    @property
    def ok(self) -> bool:
        return self.miss is None


class ArmKinematics:
    """IK for one arm of a compiled model."""

    # Seed postures (7 joints, for the right arm; mirrored for the left).
    SEEDS = (
        (-0.3, 0.5, -1.5, -1.6, 0.0, -1.2, 0.0),
        (-0.6, 0.3, -1.5, -1.2, -1.5, -1.2, 0.0),
        (-0.2, 0.8, 0.0, -1.8, 0.0, -0.8, 0.0),
        (-1.2, 0.0, -1.5, -1.0, 0.0, -1.0, 0.0),
        (-0.4, -0.2, -3.0, -1.5, 0.0, -1.0, 0.0),
    )

    def __init__(self, model: mujoco.MjModel, arm: Arm):
        self.model = model
        self.arm = arm
        self.scratch = mujoco.MjData(model)
        joint_ids = [model.joint(j).id for j in arm.joints]
        self.qpos_index = np.array([model.jnt_qposadr[j] for j in joint_ids])
        self.dof_index = np.array([model.jnt_dofadr[j] for j in joint_ids])
        limited = np.array([bool(model.jnt_limited[j]) for j in joint_ids])
        ranges = np.array([model.jnt_range[j] for j in joint_ids])
        self.lower = np.where(limited, ranges[:, 0], -np.inf)
        self.upper = np.where(limited, ranges[:, 1], np.inf)
        self.site_id = model.site(arm.tool_site).id
        mirror = np.array([-1, 1, -1, 1, -1, 1, -1]) if arm.side > 0 else np.ones(7)
        self.seeds = [np.asarray(s) * mirror for s in self.SEEDS]

    def forward(self, q: np.ndarray, base_qpos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Tool-frame position and rotation for arm joints ``q`` (the rest from base_qpos)."""
        self.scratch.qpos[:] = base_qpos
        self.scratch.qpos[self.qpos_index] = q
        mujoco.mj_kinematics(self.model, self.scratch)
        return (self.scratch.site_xpos[self.site_id].copy(),
                self.scratch.site_xmat[self.site_id].reshape(3, 3).copy())

    def solve(self, target_pos, target_rot, base_qpos, initial: np.ndarray | None = None,
              axis_only: bool = False, iterations: int = 150, seeded: bool = True) -> IKResult:
        """Best IK solution over the initial guess and the seed postures (only the initial
        guess when not ``seeded``: a solution on the same branch as it, for a path).

        ``axis_only``: constrain only the approach axis (gripper x), leaving its roll free.
        """
        best = None
        guesses = ([np.asarray(initial, float)] if initial is not None else []) + \
            (self.seeds if seeded or initial is None else [])
        for guess in guesses:
            result = self._solve_from(np.asarray(target_pos, float), np.asarray(target_rot, float),
                                      base_qpos, guess, axis_only, iterations)
            if best is None or (result.position_error + 0.1 * result.rotation_error
                                < best.position_error + 0.1 * best.rotation_error):
                best = result
            if result.ok(0.002, 0.02):
                break
        return best

    def reach(self, poses, base_qpos, position_tol: float = 0.01, rotation_tol: float = 0.08) -> Reach:
        """The reach check before a move: IK (on scratch data, the robot does not move) for
        each (position, rotation) of ``poses`` in order, each seeded by the solution before
        it as the arm would go from one to the next, with the rest of the robot at
        ``base_qpos`` (the world joint where the robot will stand)."""
        worst, q = None, None
        for index, (position, rotation) in enumerate(poses):
            result = self.solve(position, rotation, base_qpos, initial=q)
            if worst is None or result.position_error > worst.position_error:
                worst = result
            if not result.ok(position_tol, rotation_tol):
                return Reach(index, result)
            q = result.q
        return Reach(None, worst)

    def _solve_from(self, target_pos, target_rot, base_qpos, q, axis_only, iterations) -> IKResult:
        model, data = self.model, self.scratch
        q = np.clip(q.copy(), self.lower, self.upper)
        jacp = np.zeros((3, model.nv))
        jacr = np.zeros((3, model.nv))
        damping = 1e-3
        pos_err = rot_err = np.inf
        for _ in range(iterations):
            data.qpos[:] = base_qpos
            data.qpos[self.qpos_index] = q
            mujoco.mj_kinematics(model, data)
            mujoco.mj_comPos(model, data)
            position = data.site_xpos[self.site_id]
            rotation = data.site_xmat[self.site_id].reshape(3, 3)
            e_pos = target_pos - position
            if axis_only:
                e_rot = np.cross(rotation[:, 0], target_rot[:, 0])
            else:
                e_rot = 0.5 * sum(np.cross(rotation[:, i], target_rot[:, i]) for i in range(3))
            pos_err, rot_err = float(np.linalg.norm(e_pos)), float(np.linalg.norm(e_rot))
            if pos_err < 1e-4 and rot_err < 1e-3:
                break
            mujoco.mj_jacSite(model, data, jacp, jacr, self.site_id)
            jac = np.vstack([jacp[:, self.dof_index], 0.5 * jacr[:, self.dof_index]])
            error = np.concatenate([e_pos, 0.5 * e_rot])
            step = jac.T @ np.linalg.solve(jac @ jac.T + damping * np.eye(6), error)
            scale = min(1.0, 0.3 / max(np.abs(step).max(), 1e-9))
            q = np.clip(q + scale * step, self.lower, self.upper)
        if not np.isfinite(rot_err):
            rot_err = np.inf
        # Report the rotation error as an angle estimate (|sin| of the misalignment).
        return IKResult(q, pos_err, rot_err)
