"""Limits of the QP controller, one a module, each giving its :class:`~.limit.Bounds` on ``q̇``:

- :class:`VelocityLimit`: ``-v_max <= q̇ <= v_max`` (:mod:`.velocity_limit`);
- :class:`ConfigurationLimit`: joint position limits over the next step (:mod:`.configuration_limit`);
- :class:`FieldOfViewLimit`: the features stay inside the image, soft (:mod:`.field_of_view_limit`);
- :class:`TableLimit`: the gripper stays above the table, hard (:mod:`.table_limit`).
"""

from .configuration_limit import ConfigurationLimit
from .field_of_view_limit import FieldOfViewLimit
from .limit import Bounds, Limit
from .table_limit import TableLimit
from .velocity_limit import VelocityLimit

__all__ = ["Bounds", "ConfigurationLimit", "FieldOfViewLimit", "Limit", "TableLimit", "VelocityLimit"]
