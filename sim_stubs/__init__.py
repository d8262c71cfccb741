"""Simulated hardware and scripted stub drivers. Never used by a real robot."""
