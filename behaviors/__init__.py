"""MOOS-style behaviours and the helm that arbitrates them (no Zenoh, no simulator, no files but .bhv text)."""
