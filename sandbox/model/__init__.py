"""Pure maths (numpy/scipy only): graphs, levels, laws, sensing, analysis, the ideal twin, metrics."""
