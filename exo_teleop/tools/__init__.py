"""The `exo-teleop` command line."""
