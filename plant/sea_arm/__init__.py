"""Paper B's plant: the cable-driven SEA upper-limb exoskeleton with its wearer's arm."""
