"""The world for dry runs: ship, AUV dynamics, currents, sensors, acoustics and magnetics."""
