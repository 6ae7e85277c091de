"""Black-line attack patterns: families and their parameters, and the canvas they paint."""
