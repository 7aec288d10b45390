"""The synthetic clothed subject: motions, garment and scans with ground truth for any pose."""
