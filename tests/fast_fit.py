"""A small fit search for the tests of the plumbing (the default search is tested on its own)."""

from axlebox.process.fit import FitOptions

#: The multi-channel inverse at one lag set: what a pipeline test needs, seconds not minutes.
FAST = FitOptions(methods=("miso",), lags=(5,))
