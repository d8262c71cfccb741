"""py_trees leaves with ports, and the pure decisions they make."""
