"""arm_executive package."""
