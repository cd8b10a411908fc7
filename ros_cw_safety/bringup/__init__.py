"""Launch-free bring-up: one YAML file, one OS process per node, supervised."""
