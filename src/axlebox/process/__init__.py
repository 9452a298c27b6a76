"""axlebox.process stage."""
