"""The whole-body controller's tasks, one per module, and the task seam (``base``).

Each module holds one task: its configuration group (a ``TaskConfig`` dataclass that
``WholeBodyControllerConfig`` embeds as one field) and its ``Task``. The controller
builds the tasks from its configuration's groups, in field order, into one
``TaskStack``.
"""

from drake_handmpc.whole_body.tasks.angular_momentum import (
    AngularMomentumTask,
    AngularMomentumTaskConfig,
)
from drake_handmpc.whole_body.tasks.base import (
    Task,
    TaskConfig,
    TaskModel,
    TaskStack,
    TickReferences,
    orientation_acceleration,
    pd_acceleration,
    rotation_error,
    yaw_of,
    yaw_rotation,
)
from drake_handmpc.whole_body.tasks.com import ComTask, ComTaskConfig
from drake_handmpc.whole_body.tasks.free_arm import FreeArmTask, FreeArmTaskConfig
from drake_handmpc.whole_body.tasks.hand_axis import HandAxisTask, HandAxisTaskConfig
from drake_handmpc.whole_body.tasks.hand_position import HandPositionTask, HandPositionTaskConfig
from drake_handmpc.whole_body.tasks.pelvis import PelvisTask, PelvisTaskConfig
from drake_handmpc.whole_body.tasks.posture import PostureTask, PostureTaskConfig
from drake_handmpc.whole_body.tasks.swing_foot import (
    SwingFootTask,
    SwingFootTaskConfig,
    SwingTrajectory,
)
from drake_handmpc.whole_body.tasks.torso import TorsoTask, TorsoTaskConfig

__all__ = [
    "AngularMomentumTask", "AngularMomentumTaskConfig", "ComTask", "ComTaskConfig",
    "FreeArmTask", "FreeArmTaskConfig", "HandAxisTask", "HandAxisTaskConfig", "HandPositionTask",
    "HandPositionTaskConfig", "PelvisTask", "PelvisTaskConfig", "PostureTask",
    "PostureTaskConfig", "SwingFootTask", "SwingFootTaskConfig", "SwingTrajectory", "Task",
    "TaskConfig", "TaskModel", "TaskStack", "TickReferences", "TorsoTask", "TorsoTaskConfig",
    "orientation_acceleration", "pd_acceleration", "rotation_error", "yaw_of", "yaw_rotation",
]
