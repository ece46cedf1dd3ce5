"""The S2HGD-style dataset: storage, torch Dataset, splits and dataset cards."""
