"""Everything that talks to a robot: interfaces, wire messages, frames, transports, hardware."""
