"""evaluation: mesh metrics against ground truth and their tables."""
