"""Sim-B transition datasets on disk (``dataset``): what ``fcvp-rl collect`` writes and the
force model trains on."""
