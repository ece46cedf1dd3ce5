"""Object library: procedural parametric families and mesh-folder loading."""
