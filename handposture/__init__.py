"""Glove hand-posture tracking: hand model, kinematics, rendering and the tracker (no robots here).

Importing the package makes FFmpeg (inside OpenCV) quiet: its log lines ("[mpeg4 @ 0x...] header
damaged" for each corrupt frame) would add stray lines to stderr, where the project reports undecodable
frames itself. An ``OPENCV_FFMPEG_LOGLEVEL`` already set is kept.
"""

import os

os.environ.setdefault("OPENCV_FFMPEG_LOGLEVEL", "-8")  # AV_LOG_QUIET; read when a video is opened
