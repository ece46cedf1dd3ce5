"""Ground-truth grasp synthesis by optimization, filtering and annotation import."""
