"""Controls: bases of space-time modes, controls in them, and measures of their wave shape."""
