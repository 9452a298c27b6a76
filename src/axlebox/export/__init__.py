"""axlebox.export stage."""
