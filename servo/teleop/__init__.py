"""Teleoperation: from a posture track to the desired gripper trajectory.

The master-slave mapping (:mod:`.mapping`), the grasp geometry of a tracked hand (:mod:`.grasp`), the
desired trajectory with its outlier bridging (:mod:`.desired`), the clutch (:mod:`.clutch`), and the
scripted operator demonstrations the trials render and track (:mod:`.demonstration`).
"""
