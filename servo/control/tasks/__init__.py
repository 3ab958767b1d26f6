"""Tasks of the QP controller, one a module, each giving an :class:`~.task.Objective` ``(H, c)``:

- :class:`FeatureTask`: the desired image features (:mod:`.feature_task`);
- :class:`PostureTask`: a low-weight pull to a rest posture (:mod:`.posture_task`);
- :class:`DampingTask`: damping (:mod:`.damping_task`);
- :class:`PoseTask`: a low-weight pull to the desired TCP pose, the tie-breaker of three points
  (:mod:`.pose_task`).
"""

from .damping_task import DampingTask
from .feature_task import FeatureTask
from .pose_task import PoseTask
from .posture_task import PostureTask
from .task import Objective, Task

__all__ = ["DampingTask", "FeatureTask", "Objective", "PoseTask", "PostureTask", "Task"]
