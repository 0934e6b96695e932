"""I/O at the edge: the strict YAML loader, validation, recording, readback, figures, viewer."""
