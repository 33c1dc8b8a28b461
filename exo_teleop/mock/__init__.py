"""Device emulators around the core plant (mock hardware)."""
