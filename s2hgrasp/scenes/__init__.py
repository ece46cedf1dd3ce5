"""Scene construction: objects settled on a table, camera rings, depth ray casting."""
