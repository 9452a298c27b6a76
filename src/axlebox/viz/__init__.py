"""axlebox.viz stage."""
