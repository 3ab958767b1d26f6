"""meshcat visual inspection: the hand replica, the arm and the grasp trials, live and as a page.

- :mod:`.hand_replica`: the reconstructed hand (palm, phalanx cylinders, glove-coloured tip spheres,
  palm dots) in the hand camera's frame or any frame, the ground truth semi-transparent beside it;
- :mod:`.arm_view`: the arm's real meshes (Pinocchio's meshcat visualiser), table, object, robot
  camera frustum, gripper feature points, desired and real gripper paths;
- :mod:`.animation`: a track, a servo log or a trial as one meshcat animation with its time line;
- :mod:`.page`: the self-contained static page, written atomically (:func:`write_trial_page`);
- :mod:`.server`: a meshcat server on loopback on a chosen port.

The servo log file it plays is :mod:`servo.control.log_file`.
"""

from .animation import Inspection
from .draw import View
from .hand_replica import CAMERA_UPRIGHT, HandReplica
from .page import external_references, write_page, write_trial_page
from .server import MeshcatServer, ViewerError

__all__ = ["CAMERA_UPRIGHT", "HandReplica", "Inspection", "MeshcatServer", "View", "ViewerError",
           "external_references", "write_page", "write_trial_page"]
