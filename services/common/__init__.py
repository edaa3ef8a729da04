"""What every process shares: the robot's description and limits, planar maths, the wheel limiter, the camera
intrinsics and the run configuration (docs/architecture.md, "One home for each idea").

Pure, and at the bottom of the layering with ``messages``: it imports nothing of ours above it.
"""
