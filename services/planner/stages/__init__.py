"""The stages every planner shares: the search turn, the final right-angle approach, the capture pose, the
clearance guard and the limited command."""
