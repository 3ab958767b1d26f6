"""``handservo live``: the arm follows the glove in real time.

``source`` (newest-frame capture thread), ``robot_interface`` (the arm's interface and a simulated
arm), ``causal_desired`` (the causal desired-grasp estimator), ``control`` (the fixed-rate control
thread), ``loop`` (the pipeline), ``metrics``, ``outputs``, ``view`` (live meshcat) and ``session``
(the pieces put together).
"""
