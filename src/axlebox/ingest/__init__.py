"""axlebox.ingest stage."""
