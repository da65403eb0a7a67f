"""The vehicle agent: sensors in, on-board navigation, helm, the paper's controllers, actuators out."""
