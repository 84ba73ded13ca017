"""Helpers with no robot or learning content: atomic file writes, provenance (git revision, device name),
argparse value types. Imports nothing else from warp_quad."""
