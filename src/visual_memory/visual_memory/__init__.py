"""visual_memory package."""
