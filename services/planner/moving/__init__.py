"""The ``moving`` planner: receding-horizon minimum-time capture (docs/planner.md, "The moving planner")."""
