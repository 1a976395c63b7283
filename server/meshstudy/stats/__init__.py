"""Statistics: arrays in, numbers out (MOS, confidence intervals, screening, correlations)."""
