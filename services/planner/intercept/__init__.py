"""The ``intercept`` planner and the parts only it uses: the meeting search over arc-straight-arc chains, their
speed profiles, the reference tracker, and the tail chase."""
