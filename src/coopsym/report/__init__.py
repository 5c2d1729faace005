"""Reports: read results, never recompute them."""
