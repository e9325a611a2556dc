"""Scripted experiments: the paper's Section 4 (S1-S5), the singularity study, comparisons."""
