"""
Space subdivision, geofencing and alerts (papers' section 2.3), pure: no rclpy.

- :mod:`.geometry`: zones, the machine pose and the motion area swept by the machine;
- :mod:`.pit`: the semi-underground zone from ground below the site level;
- :mod:`.site_file`: the zones YAML (configured fences, resources, modifiers);
- :mod:`.framework`: agents, modifiers, resources and activities;
- :mod:`.alerts`: input staleness, machine state and the per-agent alert state machine;
- :mod:`.transgressions`: the append-only transgression log.
"""
