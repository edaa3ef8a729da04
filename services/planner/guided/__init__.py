"""The guided planners: the paper's (section 4) and the classic baselines (pure pursuit, proportional navigation),
each a guidance law in the frame of guidance.py."""
