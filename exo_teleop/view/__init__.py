"""The live view of a session (exo-teleop view): scene geometry, and the Rerun logger."""
