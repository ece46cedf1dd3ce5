"""Hand models behind one interface: the official MANO (user-supplied) and the shipped open hand."""
