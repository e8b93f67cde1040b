"""The closed-loop simulation: trials, vehicles, perception, the trial stream."""
