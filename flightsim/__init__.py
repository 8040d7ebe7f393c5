"""Fly missions in JSBSim (L1 guidance, TECS) and score the flown trajectory."""
