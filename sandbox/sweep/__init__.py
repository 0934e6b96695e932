"""Parameter sweeps: spec, plan, variant process, table, executors, runner."""
