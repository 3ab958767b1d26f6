"""Arms, gripper feature points, the robot camera and the default scene.

- :func:`robots.arm.load_arm` (``"panda"``, ``"ur5"``): Pinocchio models from the installed
  example-robot-data (no environment variable), TCP frame, URDF joint limits, gripper, feature point
  sets. For display: ``arm.model``, ``arm.visual_model``, ``arm.collision_model``, ``arm.package_dir``
  and ``arm.full_configuration(q, aperture_m)``.
- :class:`robots.feature_points.FeaturePointSet`: points fixed in the TCP frame (sets ``"2"``, ``"3"``,
  ``"4"`` in ``robots/data/robots.toml``).
- :class:`robots.gripper.Gripper`: fingers following a commanded aperture.
- :mod:`robots.camera`: the robot camera (``handposture.camera.PinholeCamera`` with its pose in the
  robot base frame, eye-to-hand), :func:`~robots.camera.look_at`, :func:`~robots.camera.check_sees_points`.
- :func:`robots.scene.default_scene`: table, object, workspace and the camera placed so the workspace
  fills the image (``robots/data/scene.toml``).
"""
